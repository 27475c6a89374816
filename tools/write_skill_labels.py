"""Write segmentation labels into a copy of an lfud dataset (skill_index + lerobot subtask rows).

The same as the ``lfud-label-dataset`` console script; formats in the ``lfud.segmentation_file`` module docstring.
Run ``python tools/write_skill_labels.py --help`` for the options.
"""

from lfud.convert.labels import main

if __name__ == "__main__":
    raise SystemExit(main())
