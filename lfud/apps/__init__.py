"""Command-line apps (Hydra): ``lfud-record``, ``lfud-learn``, ``lfud-replay``, ``lfud-run``, ``lfud-viz``.

Importing this package fixes the process environment before any heavy library is imported
(headless MuJoCo is set by :mod:`lfud` itself): no calls to the
Hugging Face Hub (every dataset lfud reads is local) and one BLAS thread per process (both only
where the user has not set them). An app that runs also starts no Python child process that imports
from the current directory (:func:`safe_children`); importing an app's module as a library
(``from lfud.apps.viz import load_learned``) leaves that alone.
"""

import functools
import os
from typing import Any, Callable

os.environ.setdefault("HF_HUB_OFFLINE", "1")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def safe_children(main: Callable[..., Any]) -> Callable[..., Any]:
    """Decorate an app's console-script entry point (outermost): while it runs, and for the Python child
    processes it starts, the current directory is not importable (``PYTHONSAFEPATH``, Python 3.11+).

    ``python -m`` and ``python -c`` put the working directory first on ``sys.path``, so the launchers'
    worker processes (``hydra/launcher=joblib`` starts them so, before the app's own code runs in them)
    would run a ``queue.py`` or ``numpy.py`` lying where the app was started. Set on entry, not at import,
    so that a program importing an app's module as a library keeps its own environment.
    """

    @functools.wraps(main)
    def run(*args: Any, **kwargs: Any) -> Any:
        os.environ["PYTHONSAFEPATH"] = "1"
        return main(*args, **kwargs)

    run.lfud_safe_children = True  # type: ignore[attr-defined]  (the tests check every app has it)
    return run
