"""Export a segmented lfud dataset as one LeRobot dataset per skill.

The same as the ``lfud-export-skills`` console script; formats in the ``lfud.segmentation_file`` module docstring.
Run ``python tools/export_skills.py --help`` for the options.
"""

from lfud.convert.export import main

if __name__ == "__main__":
    raise SystemExit(main())
