"""Convert joint-angle recordings (CSV/NPZ) plus an object-pose YAML into an lfud LeRobot dataset.

The same as the ``lfud-convert`` console script; formats in the ``lfud.convert.recordings`` module docstring.
Run ``python tools/convert_recordings.py --help`` for the options.
"""

from lfud.convert.recordings import main

if __name__ == "__main__":
    raise SystemExit(main())
