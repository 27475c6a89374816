"""Small file helpers: atomic writes, so a failure never leaves a half-written output; reading files users give
lfud safely (``.npz`` arrays by declared size, paths that stay inside the file's folder)."""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from lfud.errors import InputError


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


#: The most array data lfud decompresses from one ``.npz`` a user gave it (1 GiB): far above any
#: library, recording, label file or camera frame lfud writes, far below what a crafted header can
#: claim (a few MB of deflated zeros declare gigabytes).
MAX_NPZ_BYTES = 1 << 30


class NpzArchive:
    """A user's ``.npz`` read array by array: only the arrays asked for are decompressed, never unpickled.

    Each array's shape and dtype come from its ``.npy`` header (:meth:`header`, which decompresses
    only the header's few bytes), so a caller checks them before :meth:`read` allocates anything;
    :meth:`read` itself refuses an array whose declared size (shape × itemsize) would take the data
    read through this archive over ``max_bytes``. Arrays nobody asks for cost nothing. Errors are
    ``error(message)``, the message naming the file and the array (e.g. a :class:`lfud.errors.InputError`
    subclass of the caller's format).

    Use as a context manager (``with NpzArchive(path) as npz: ...``).

    Raises (on opening):
        zipfile.BadZipFile: not a zip at all ("no zip structure"; numpy alone would try it as a
            pickle and say "pickled (object) data"), or a broken one; OSError.
    """

    def __init__(self, path: str | os.PathLike, max_bytes: int = MAX_NPZ_BYTES, error: Callable[[str], Exception] = InputError) -> None:
        self.path = Path(path)
        self.error = error
        self.max_bytes = self._left = int(max_bytes)
        self._headers: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
        if not zipfile.is_zipfile(self.path):
            raise zipfile.BadZipFile("no zip structure")
        self._zip = zipfile.ZipFile(self.path)
        # numpy names an array after its member without ".npy"; members that are not arrays are never read
        self._members = {name[:-4]: name for name in self._zip.namelist() if name.endswith(".npy")}

    def __enter__(self) -> "NpzArchive":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()

    def keys(self) -> list[str]:
        """The names of the arrays in the archive (read from the zip's directory, nothing decompressed)."""
        return list(self._members)

    def __contains__(self, key: object) -> bool:
        return key in self._members

    def header(self, key: str) -> tuple[tuple[int, ...], np.dtype]:
        """``(shape, dtype)`` that array ``key`` declares; an object dtype (it needs pickle) is refused."""
        if key not in self._headers:
            if key not in self._members:
                raise self.error(f"{self.path}: array '{key}' is missing")
            try:
                with self._zip.open(self._members[key]) as f:
                    version = np.lib.format.read_magic(f)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(f)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(f)
                    else:
                        raise ValueError(f".npy format version {version} is not supported")
            except (ValueError, EOFError, OSError, zipfile.BadZipFile) as err:
                raise self.error(f"{self.path}: array '{key}' has no readable .npy header ({type(err).__name__}: {err})") from None
            if dtype.hasobject:
                raise self.error(f"{self.path}: array '{key}' holds Python objects (dtype {dtype}), which need pickle; store plain numeric or string arrays")
            self._headers[key] = (tuple(int(n) for n in shape), dtype)
        return self._headers[key]

    def read(self, key: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
        """Array ``key``; with ``shape``, its declared shape must be that (checked before decompressing).

        Raises ``error``: missing, another shape, over the archive's ``max_bytes``, or truncated/corrupt data.
        """
        declared, dtype = self.header(key)
        if shape is not None and declared != tuple(shape):
            raise self.error(f"{self.path}: array '{key}' must have shape {tuple(shape)}, got {declared}")
        size = math.prod(declared) * dtype.itemsize
        if size > self._left:
            raise self.error(f"{self.path}: array '{key}' declares shape {declared} of {dtype} ({size:,} bytes), more than the "
                             f"{self._left:,} bytes left of the {self.max_bytes:,} lfud reads from one .npz: refusing to load it")
        self._left -= size
        try:
            with self._zip.open(self._members[key]) as f:
                return np.lib.format.read_array(f, allow_pickle=False)
        except (ValueError, EOFError, OSError, zipfile.BadZipFile) as err:  # e.g. a truncated member
            raise self.error(f"{self.path}: array '{key}' cannot be read ({type(err).__name__}: {err})") from None


def read_npz_arrays(path: str | os.PathLike, keys: Iterable[str], *, max_bytes: int = MAX_NPZ_BYTES,
                    error: Callable[[str], Exception] = InputError) -> dict[str, np.ndarray]:
    """The arrays named ``keys`` that the ``.npz`` at ``path`` has (see :class:`NpzArchive`: the others are
    never decompressed, sizes are checked from the headers first, nothing is unpickled).

    Raises:
        zipfile.BadZipFile: not a zip, or a broken one; ``error``: an array that cannot be read or is too large.
    """
    with NpzArchive(path, max_bytes, error) as npz:
        return {key: npz.read(key) for key in keys if key in npz}


def contained_path(base: str | os.PathLike, relative: Any, what: str, error: Callable[[str], Exception] = InputError) -> Path:
    """``base / relative`` for a path read out of a file a user gave lfud, which must stay inside ``base``.

    A file someone hands over must not make lfud read (or copy out) anything else on the machine:
    ``relative`` must be a relative path without ``..`` components that, with symbolic links
    followed, still resolves inside ``base``. ``what`` names the file and the field for the message
    (``"dataset.json field 'camera_files.3'"``). The path need not exist.

    Raises:
        ``error(message)`` (default :class:`lfud.errors.InputError`): naming ``what``, the value and ``base``.
    """
    base = Path(base)
    if not isinstance(relative, str) or not relative:
        raise error(f"{what} must be a path relative to {base} (a non-empty string), got {relative!r}")
    path = Path(relative)
    if path.is_absolute() or ".." in path.parts:
        raise error(f"{what} is {relative!r}: it must be a path inside {base}, relative to it and without '..'")
    resolved = (base / path).resolve()
    if not resolved.is_relative_to(base.resolve()):
        raise error(f"{what} is {relative!r}, which leads outside {base} (a symbolic link to {resolved}): refusing to read it")
    return base / path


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
