"""Command-line apps (Hydra): ``lfud-record``, ``lfud-learn``, ``lfud-replay``, ``lfud-run``, ``lfud-viz``.

Importing this package fixes the process environment before any heavy library is imported:
headless MuJoCo (``MUJOCO_GL=egl`` must precede the first ``import mujoco``), no calls to the
Hugging Face Hub (every dataset lfud reads is local), one BLAS thread per process, and no Python
child process that imports from the current directory: ``python -m`` puts it first on ``sys.path``,
so the launchers' worker processes (``hydra/launcher=joblib`` starts them as ``python -m``) would
run a ``queue.py`` or ``numpy.py`` lying where the app was started (``PYTHONSAFEPATH``, Python 3.11+).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["PYTHONSAFEPATH"] = "1"
