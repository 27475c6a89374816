"""Dataset plugins: sources of demonstrations."""
