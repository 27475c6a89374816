"""Small file helpers: atomic writes, so a failure never leaves a half-written output; reading files users give
lfud safely (``.npz`` arrays by declared size, paths that stay inside the file's folder).

Every output is written beside its destination under a temporary name and renamed into place
(:func:`atomic_output` for a file, :func:`staging_folder` + :func:`install` for a folder). The
temporary names are lfud's own, ``.<name>.lfud-<kind>-<pid>-<host>-<8 hex digits>[<suffix>]``
(``kind``: ``partial`` being written, ``old`` a replaced output set aside, ``tmp`` a file), so
what a killed process leaves behind is recognised, and removed by the next write to the same
destination (:func:`remove_stale_temporaries`). ``overwrite`` replaces only what lfud wrote
(:func:`check_replaceable`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import secrets
import shutil
import socket
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path, PurePosixPath
from typing import Any, Callable, Iterable, Iterator, Mapping

import numpy as np

from lfud.errors import InputError, OutputError, OutputExistsError

log = logging.getLogger("lfud.files")

#: This machine in temporary names (``-`` and dots replaced: the name's fields are ``-``-separated)
_HOST = re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname()) or "host"
#: A temporary entry of another machine (its process cannot be checked) or of an older lfud (no pid in its
#: name) is stale once untouched this long; no lfud write takes a day between two changes of its folder.
STALE_AFTER_SECONDS = 24 * 3600


def temporary_name(target: Path, kind: str, suffix: str = "") -> Path:
    """A fresh temporary path beside ``target`` (not created): ``.<name>.lfud-<kind>-<pid>-<host>-<hex><suffix>``."""
    return target.with_name(f".{target.name}.lfud-{kind}-{os.getpid()}-{_HOST}-{secrets.token_hex(4)}{suffix}")


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def remove_stale_temporaries(target: Path) -> list[str]:
    """Remove what interrupted lfud writes to ``target`` left beside it; log one line naming them.

    Only entries of lfud's own naming for exactly this ``target`` count (see the module docstring),
    and only stale ones: written by a process of this machine that is gone (a live writer, even one
    writing the same destination now, is left alone), or by another machine or an older lfud
    (its ``.<name>.partial-XXXXXXXX``, ``.<name>.tmp-XXXXXXXX`` folders) and untouched for
    :data:`STALE_AFTER_SECONDS`. A set-aside earlier output (``old``) whose ``target`` is missing
    (the kill fell between the two renames of a replacement) is moved back onto ``target`` instead.
    Returns the names removed or restored.
    """
    target = Path(target)
    parent = target.parent
    name = re.escape(target.name)
    ours = re.compile(rf"\.{name}\.lfud-(?P<kind>partial|old|tmp)-(?P<pid>\d+)-(?P<host>[A-Za-z0-9_]+)-[0-9a-f]{{8}}({re.escape(target.suffix)})?")
    legacy = re.compile(rf"\.{name}\.(partial|tmp)-[a-z0-9_]{{8}}")  # tempfile.mkdtemp's names, as lfud named them before
    try:
        entries = list(os.scandir(parent))
    except OSError:  # no folder yet: nothing left behind
        return []
    done = []
    for entry in entries:
        match = ours.fullmatch(entry.name)
        if not (match or (legacy.fullmatch(entry.name) and entry.is_dir(follow_symlinks=False))):
            continue
        try:
            age = time.time() - entry.stat(follow_symlinks=False).st_mtime
        except OSError:  # removed meanwhile
            continue
        if match and match["host"] == _HOST:
            if _process_alive(int(match["pid"])):
                continue
        elif age < STALE_AFTER_SECONDS:
            continue
        path = Path(entry.path)
        if match and match["kind"] == "old" and not (target.exists() or target.is_symlink()):
            os.rename(path, target)
            done.append(f"{entry.name} (restored as {target.name}: a replacement of it was interrupted)")
        else:
            _remove(path)
            done.append(entry.name)
    if done:
        log.warning("removed what an interrupted lfud write to %s left in %s: %s", target.name, parent, ", ".join(done))
    return done


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@contextmanager
def staging_folder(target: Path) -> Iterator[Path]:
    """A new empty folder beside ``target`` to build it in (same file system, so :func:`install` is one rename);
    always removed on exit. Stale temporaries of ``target`` are removed first (:func:`remove_stale_temporaries`).
    The folder has the user's umask (``tempfile.mkdtemp`` would make it 0700)."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(target)
    staging = temporary_name(target, "partial")
    staging.mkdir()
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def install(built: Path, target: Path) -> None:
    """Rename ``built`` onto ``target``. An existing ``target`` is first renamed aside (``old``) and deleted only
    once ``built`` is in place; it is renamed back if that fails (and restored by the next write after a kill)."""
    if not (target.exists() or target.is_symlink()):
        os.rename(built, target)
        return
    aside = temporary_name(target, "old")
    os.rename(target, aside)
    try:
        os.rename(built, target)
    except BaseException:
        os.rename(aside, target)
        raise
    _remove(aside)


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` on success, removed on failure.

    The temporary file ends like ``path`` (``np.savez`` appends ``.npz`` to a name without it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = temporary_name(path, "tmp", path.suffix)
    os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))  # outputs are ordinary files
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def lfud_version() -> str:
    """The installed lfud's version (``unknown`` when run from a plain checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lfud")
    except PackageNotFoundError:
        return "unknown"


def check_writable(path: Path, what: str) -> None:
    """Before any work: ``path`` (to be created or replaced) can be written, i.e. its nearest existing ancestor
    is a folder this process may create entries in (a read-only folder would be found only at the end).

    Raises:
        OutputError: naming ``what``, ``path`` and the folder that cannot be written.
    """
    path = Path(path).absolute()
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{what} {path} cannot be written: {folder} is not a folder")
    try:  # try it: os.access does not see read-only mounts, and root passes every mode check
        probe = temporary_name(folder / "write-check", "tmp")
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        probe.unlink()
    except OSError as err:
        raise OutputError(f"{what} {path} cannot be written: folder {folder} is not writable ({err.strerror or err}); choose another output") from None


def write_manifest(root: Path, marker: str, writer: str, **facts: Any) -> None:
    """Mark ``root`` as lfud's output: ``root/<marker>`` (JSON) records ``written_by: lfud``, the version, ``writer``
    (the function that wrote it), ``facts``, ``files``: every regular file under ``root`` now, and ``links``: every
    symbolic link (relative, ``/``-separated paths; links are not followed), which is what ``overwrite`` may later
    delete (:func:`check_replaceable`)."""
    files, links = [], []
    for current, dirs, names in os.walk(root):  # os.walk lists a link to a folder among dirs and does not enter it
        here = Path(current).relative_to(root)
        for name in dirs + names:
            path = Path(current) / name
            if path.is_symlink():
                links.append((here / name).as_posix())
            elif not path.is_dir():
                files.append((here / name).as_posix())
    _write_manifest_payload(root / marker, {"written_by": "lfud", "lfud_version": lfud_version(), "writer": writer, **facts,
                                            "files": sorted(f for f in files if f != marker), "links": sorted(links)})


def record_in_manifest(root: Path, marker: str, files: Iterable[str]) -> None:
    """Add ``files`` (regular files that lfud is about to write under ``root``) to the manifest ``root/<marker>``
    (:func:`write_manifest`), so that ``overwrite`` may later replace them too. Recorded before they are written:
    a kill in between leaves a manifest naming a file that is not there, never an output of lfud's it does not name."""
    payload = json.loads((root / marker).read_text())
    payload["files"] = sorted({*payload["files"], *files})
    _write_manifest_payload(root / marker, payload)


def _write_manifest_payload(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(payload, indent=2) + "\n")


def read_manifest(root: Path, marker: str) -> dict[str, str] | None:
    """What lfud recorded writing under ``root`` (:func:`write_manifest`): relative path -> ``"file"`` (a regular
    file, the marker included) or ``"link"`` (a symbolic link); None if ``root`` has no such marker of lfud's.

    Raises:
        OutputExistsError: the manifest names a path outside ``root`` (absolute or with ``..``): a manifest is a
            file a user may have been handed, so it is not trusted at all.
    """
    try:
        payload = read_json(root / marker, f"manifest {root / marker}")
    except (OSError, ValueError):  # unreadable, not JSON, or too large (InputError is a ValueError): not lfud's
        return None
    if not (isinstance(payload, dict) and payload.get("written_by") == "lfud"):
        return None
    files, links = payload.get("files"), payload.get("links", [])
    if not all(isinstance(entries, list) and all(isinstance(e, str) and e for e in entries) for entries in (files, links)):
        return None
    for entry in (*files, *links):
        if entry.startswith("/") or ".." in entry.split("/"):
            raise OutputExistsError(f"{root / marker} lists {entry!r} among the files lfud wrote in {root}: not a path inside it "
                                    "(absolute or with '..'), so this marker is not lfud's; remove the folder yourself or choose another output")
    return {**{f: "file" for f in files}, **{link: "link" for link in links}, marker: "file"}


def foreign_entries(root: Path, known: Mapping[str, str], names: Iterable[str] | None = None) -> list[str]:
    """Entries under ``root`` that lfud did not write there (relative, ``/``-separated, sorted).

    An entry is lfud's only if ``known`` records it as what it is now (``"file"``: a regular file,
    ``"link"``: a symbolic link, which is never followed); a folder is lfud's only if everything in
    it is. So a user's folder where lfud wrote a link, or a folder under a name lfud wrote a file
    under, is foreign. A folder holding nothing ``known`` is named once, with a trailing ``/``, not
    file by file. ``names``: look only at these entries of ``root`` (default: all of them).
    """
    folders = {parent.as_posix() for rel in known for parent in PurePosixPath(rel).parents if parent != PurePosixPath(".")}
    foreign: list[str] = []

    def visit(rel: str) -> None:
        path = root / rel
        kind = "link" if path.is_symlink() else "file" if path.is_file() else "folder" if path.is_dir() else "other"
        if kind == "folder" and rel in folders:
            for child in os.listdir(path):
                visit(f"{rel}/{child}")
        elif known.get(rel) != kind:  # "other": a fifo, socket or device, never lfud's
            foreign.append(f"{rel}/" if kind == "folder" else rel)

    for name in os.listdir(root) if names is None else names:
        if (root / name).exists() or (root / name).is_symlink():
            visit(name)
    return sorted(foreign)


def listed(entries: list[str], most: int = 5) -> str:
    """The first ``most`` of ``entries`` for a message, comma-separated, then how many more."""
    return ", ".join(entries[:most]) + (f" and {len(entries) - most} more" if len(entries) > most else "")


def check_replaceable(path: Path, overwrite: bool, hint: str, known_files: Callable[[Path], Mapping[str, str] | None], what: str) -> None:
    """Refuse to write ``path`` if that would delete anything but an earlier output of lfud's.

    An existing ``path`` is refused without ``overwrite``. With it, only an empty folder or a folder
    lfud marked as its own output may be replaced, and only if it holds nothing but what lfud wrote
    there (``known_files(path)``: as :func:`read_manifest` gives, None when unmarked): a user's folder, a dataset
    from elsewhere, a file, or a user's ``NOTES.md`` inside an output are refused even with
    ``overwrite``, naming what would be lost. Stale temporaries of ``path`` are removed first, and
    the folder it goes in must be writable (:func:`check_writable`).

    Raises:
        OutputExistsError: naming ``path`` and why; ``hint`` says how to allow a replacement.
        OutputError: ``path`` cannot be written there.
    """
    path = Path(path)
    check_writable(path, "output")
    remove_stale_temporaries(path)
    if not path.exists() and not path.is_symlink():
        return
    if not overwrite:
        raise OutputExistsError(f"{path} already exists; refusing to overwrite it (pass {hint} to replace it)")
    keep = "refusing to replace it even with overwrite, which would delete"
    if not path.is_dir() or path.is_symlink():
        raise OutputExistsError(f"{path} exists and is not a folder lfud wrote: {keep} it; remove it yourself or choose another output")
    if not any(path.iterdir()):
        return
    known = known_files(path)
    if known is None:
        raise OutputExistsError(f"{path} exists and is not {what} lfud wrote (it has no lfud marker): {keep} what it holds; "
                                "remove it yourself or choose another output")
    foreign = foreign_entries(path, known)
    if foreign:
        raise OutputExistsError(f"{path} holds files lfud did not write there ({listed(foreign)}): {keep} them; "
                                "move them out of it or choose another output")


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
                    data_offset = f.tell()  # where the array's bytes start in the member
            except (ValueError, EOFError, OSError, zipfile.BadZipFile) as err:
                raise self.error(f"{self.path}: array '{key}' has no readable .npy header ({type(err).__name__}: {err})") from None
            if dtype.hasobject:
                raise self.error(f"{self.path}: array '{key}' holds Python objects (dtype {dtype}), which need pickle; store plain numeric or string arrays")
            shape = tuple(int(n) for n in shape)
            # The header's shape sizes the allocation: the zip entry's own size must agree with it, so that a
            # header claiming more (or fewer) bytes than the entry holds is refused before anything is allocated.
            # (One claiming more than lfud reads from a file at all is refused by that bound, in read.)
            declared = math.prod(shape) * dtype.itemsize
            stored = self._zip.getinfo(self._members[key]).file_size - data_offset
            if stored != declared and declared <= self.max_bytes:
                raise self.error(f"{self.path}: array '{key}' declares shape {shape} of {dtype} ({declared:,} bytes) in its .npy header, "
                                 f"but its zip entry holds {stored:,} bytes of data: the file is corrupt or crafted")
            self._headers[key] = (shape, dtype)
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


#: The largest JSON file lfud reads from a user (64 MiB): lfud's own JSON files (a skill library, a dataset's
#: ``meta/info.json``, ``learn.json``, metrics) are kilobytes to a few megabytes; parsing a JSON file takes
#: several times its size in memory.
MAX_JSON_BYTES = 64 << 20


def read_json(path: str | os.PathLike, what: str, max_bytes: int = MAX_JSON_BYTES, error: Callable[[str], Exception] = InputError) -> Any:
    """The parsed JSON file at ``path``, a file a user gave lfud, read only if it has at most ``max_bytes``.

    ``what`` names the file for the message (``"skill library file /x/library.json"``). A file over the
    bound is refused from its size before it is read; one with no honest size (a pipe) is read to one byte
    past the bound at most.

    Raises:
        ``error(message)`` (default :class:`lfud.errors.InputError`): the file is too large.
        OSError: it cannot be read. ``ValueError`` (``json.JSONDecodeError``, ``UnicodeDecodeError``): not
            valid JSON; callers word that in their own format's terms.
    """
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        chunks, got = [], 0
        while size <= max_bytes and got <= max_bytes:  # read(n) allocates n bytes: ask for what the file has, by the MiB
            chunk = f.read(min(max(size + 1, 1 << 20), max_bytes + 1 - got))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        data = b"".join(chunks)
    if size > max_bytes or len(data) > max_bytes:
        shown = f"{size:,} bytes" if size > max_bytes else f"more than {max_bytes:,} bytes"
        raise error(f"{what} is {shown}, more than the {max_bytes:,} bytes lfud reads from a JSON file: refusing to read it")
    return json.loads(data)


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


def write_report(stem: Path, markdown: str, record: Any) -> None:
    """A benchmark's report: ``<stem>.md`` (``markdown``) and ``<stem>.json`` (``record``; numpy values allowed).

    Both texts are made before either file is written, and each file is written atomically, so a record that
    cannot be written as JSON, or an interrupted run, leaves the earlier report whole. The folder is made if missing."""
    stem = Path(stem)
    texts = {".md": markdown.rstrip("\n") + "\n", ".json": json.dumps(record, indent=1, default=_numpy_to_json) + "\n"}
    for suffix, text in texts.items():
        with atomic_output(stem.parent / (stem.name + suffix)) as tmp:
            tmp.write_text(text)


def _numpy_to_json(obj: Any) -> Any:
    """numpy scalars and arrays as Python values (NaN stays NaN, as ``json.dumps`` writes floats); anything else is an error."""
    if isinstance(obj, (np.ndarray, np.generic)):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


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
