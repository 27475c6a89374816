"""Test-wide environment: headless rendering, no network, no user cache, one BLAS thread.

These must be set before mujoco / lerobot / numpy are first imported, hence at the top.
"""

import atexit
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["HF_HUB_OFFLINE"] = "1"
if "HF_LEROBOT_HOME" not in os.environ:  # a fresh, empty lerobot home for this run, removed when it ends
    os.environ["HF_LEROBOT_HOME"] = tempfile.mkdtemp(prefix="lfud-hf-home-")
    atexit.register(shutil.rmtree, os.environ["HF_LEROBOT_HOME"], ignore_errors=True)
os.environ.setdefault("RERUN", "off")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def load_tool():
    """``load_tool("bench_x")``: ``tools/bench_x.py`` imported as a module, registered in ``sys.modules`` (its
    dataclasses look their module up there)."""

    def load(name: str):
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "tools" / f"{name}.py")
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        return sys.modules[name]

    return load


@pytest.fixture
def run_report_tool(tmp_path):
    """``run_report_tool("bench_x.py", "report_name", *args)``: runs ``tools/bench_x.py *args --tag _pytest_...``, which
    writes ``tools/results/<report_name><tag>.json`` and ``.md``; returns ``(record, markdown text)`` and removes both files."""
    import json
    import subprocess

    repo = Path(__file__).resolve().parents[1]

    def run(tool: str, report: str, *args: str):
        tag = f"_pytest_{tmp_path.name}"
        out = repo / "tools" / "results" / f"{report}{tag}"
        try:
            done = subprocess.run([sys.executable, str(repo / "tools" / tool), *args, "--tag", tag], capture_output=True, text=True, timeout=300)
            assert done.returncode == 0, done.stderr
            return json.loads(out.with_suffix(".json").read_text()), out.with_suffix(".md").read_text()
        finally:
            for suffix in (".json", ".md"):
                out.with_suffix(suffix).unlink(missing_ok=True)

    return run
