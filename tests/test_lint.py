"""Static checks of the whole tree: pyflakes' rules (undefined names, unused imports and variables,
redefinitions) and syntax errors, through ruff. Style is not checked here."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_no_pyflakes_findings():
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--select", "F,E9", "lfud", "tests", "tools"],
                         capture_output=True, text=True, cwd=REPO, timeout=300)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
