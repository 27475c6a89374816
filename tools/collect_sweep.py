"""Collect a Hydra multirun sweep of lfud-run into a table and optionally plot it (= ``lfud-sweep-collect``).

    .venv/bin/python tools/collect_sweep.py multirun/2026-12-13/14-55-00 --plot segmenter.kappa --hue segmenter
"""

import sys

from lfud.sweeps import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
