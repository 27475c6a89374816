"""Small file helpers: atomic writes, so a failure never leaves a half-written output; reading user ``.npz`` files safely."""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` on success, removed on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    os.chmod(tmp, 0o644)  # mkstemp creates 0600; outputs are ordinary files
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def user_path(path: str | os.PathLike) -> Path:
    """A path a user gave: ``~`` expanded, a relative one taken from the current directory (the apps never
    change directory), so that it means the same when it is recorded and read back elsewhere."""
    return Path(path).expanduser().absolute()


def read_npz_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path``, never unpickling (files come from users).

    Raises:
        zipfile.BadZipFile: not a zip at all ("no zip structure"; numpy alone would try it as a
            pickle and say "pickled (object) data"), or a broken one.
        ValueError: an object array (it needs pickle); OSError.
    """
    if not zipfile.is_zipfile(path):
        raise zipfile.BadZipFile("no zip structure")
    with open(path, "rb") as f, np.load(f, allow_pickle=False) as npz:  # our handle: numpy leaks its own on a bad zip
        return {name: npz[name] for name in npz.files}


def json_ready(obj: Any) -> Any:
    """numpy scalars and arrays to Python values, recursively; NaN to ``null``, infinities to strings."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj


def write_json_atomic(path: Path, payload: dict) -> None:
    """Write ``payload`` (numpy values allowed, see :func:`json_ready`) as indented JSON to ``path`` atomically."""
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(json_ready(payload), indent=2, sort_keys=True) + "\n")


class StageTimer:
    """Wall time per pipeline stage, in seconds: ``with timer("segment"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start
