"""Test-wide environment: headless rendering, no network, no user cache, one BLAS thread.

These must be set before mujoco / lerobot / numpy are first imported, hence at the top.
"""

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("HF_LEROBOT_HOME", tempfile.mkdtemp(prefix="lfud-hf-home-"))
os.environ.setdefault("RERUN", "off")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
