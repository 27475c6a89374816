"""lfud.files: a user's .npz is read array by array within a size bound; paths read from files stay inside their folder."""

from __future__ import annotations

import io
import json
import math
import os
import tracemalloc
import zipfile

import numpy as np
import pytest

from lfud.errors import InputError
from lfud.files import MAX_JSON_BYTES, MAX_NPZ_BYTES, NpzArchive, contained_path, read_json, read_npz_arrays, write_report


def add_declared_only(path, name: str, shape: tuple[int, ...], dtype: str = "<f8") -> None:
    """Put into the .npz at ``path`` (replacing an array of that name) an array ``name`` whose .npy header
    declares ``shape`` but that holds no data: a crafted file claiming any size costs a few bytes (tests
    never allocate what it claims)."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": dtype, "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(path) as z:
        members = {member: z.read(member) for member in z.namelist() if member != f"{name}.npy"}
    with zipfile.ZipFile(path, "w") as z:
        for member, data in {**members, f"{name}.npy": header.getvalue()}.items():
            z.writestr(member, data)


def test_only_the_arrays_asked_for_are_read_and_a_huge_declared_one_costs_nothing(tmp_path):
    path = tmp_path / "a.npz"
    np.savez(path, small=np.arange(4.0))
    add_declared_only(path, "extra", (10**6, 10**6))  # 8 TB declared
    tracemalloc.start()
    try:
        arrays = read_npz_arrays(path, ["small", "absent"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert list(arrays) == ["small"] and arrays["small"].tolist() == [0, 1, 2, 3]
    assert peak < 10 << 20
    with NpzArchive(path) as npz:
        assert sorted(npz.keys()) == ["extra", "small"]
        assert npz.header("extra") == ((10**6, 10**6), np.dtype("<f8"))  # known without decompressing


def test_an_array_declaring_more_than_the_bound_is_refused_before_allocating(tmp_path):
    path = tmp_path / "a.npz"
    np.savez(path, small=np.arange(4.0))
    add_declared_only(path, "huge", (MAX_NPZ_BYTES // 8 + 1,))
    with pytest.raises(InputError, match=r"a\.npz: array 'huge' declares shape \(134217729,\) of float64 \(1,073,741,832 bytes\), more than"):
        read_npz_arrays(path, ["huge"])
    # the bound is on everything read through one archive, so many arrays cannot add up past it either
    with NpzArchive(path, max_bytes=40) as npz:
        npz.read("small")
        with pytest.raises(InputError, match=r"array 'small' .* more than the 8 bytes left of the 40"):
            npz.read("small")


def test_shape_object_arrays_and_truncated_data_are_named(tmp_path):
    path = tmp_path / "a.npz"
    np.savez(path, x=np.zeros((2, 3)), o=np.array([{}, 1], dtype=object))
    add_declared_only(path, "short", (5,))  # a header but no data: a truncated member
    with NpzArchive(path) as npz:
        with pytest.raises(InputError, match=r"a\.npz: array 'x' must have shape \(3, 2\), got \(2, 3\)"):
            npz.read("x", (3, 2))
        with pytest.raises(InputError, match=r"array 'o' holds Python objects .* need pickle"):
            npz.read("o")
        with pytest.raises(InputError, match=r"array 'short' declares shape \(5,\) of float64 \(40 bytes\) in its \.npy header, but its zip entry holds 0 bytes"):
            npz.read("short")
        with pytest.raises(InputError, match=r"array 'nope' is missing"):
            npz.read("nope")
    (tmp_path / "b.npz").write_bytes(path.read_bytes()[:-40])  # cut: the zip directory at the end is gone
    with pytest.raises(zipfile.BadZipFile):
        NpzArchive(tmp_path / "b.npz")


def test_a_header_must_declare_what_its_zip_entry_holds(tmp_path):
    """A .npy header lying about its data (more or fewer bytes than the zip entry holds, within the bound) is
    refused from the header, before read allocates what it claims (a few bytes claiming 80 MB)."""
    path = tmp_path / "a.npz"
    np.savez(path, ok=np.arange(3.0), more=np.arange(4.0))
    add_declared_only(path, "liar", (10**7,))
    with zipfile.ZipFile(path) as z:
        members = {m: z.read(m) for m in z.namelist()}
    with zipfile.ZipFile(path, "w") as z:  # 'more': its header says 3 floats, the entry holds 4
        for member, data in members.items():
            z.writestr(member, data.replace(b"(4,)", b"(3,)") if member == "more.npy" else data)
    tracemalloc.start()
    try:
        with NpzArchive(path) as npz:
            assert npz.read("ok").tolist() == [0, 1, 2]
            with pytest.raises(InputError, match=r"a\.npz: array 'liar' declares shape \(10000000,\) of float64 \(80,000,000 bytes\) "
                                                 r"in its \.npy header, but its zip entry holds 0 bytes of data: the file is corrupt or crafted"):
                npz.header("liar")
            with pytest.raises(InputError, match=r"array 'more' declares shape \(3,\) .* holds 32 bytes"):
                npz.read("more")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10 << 20


def test_json_files_are_read_only_up_to_a_bound(tmp_path):
    (tmp_path / "ok.json").write_text('{"a": [1, 2]}')
    assert read_json(tmp_path / "ok.json", "x") == {"a": [1, 2]}
    big = tmp_path / "big.json"
    with open(big, "wb") as f:  # sparse: nothing is written, and a refused file is never read
        f.truncate(MAX_JSON_BYTES + 1)
    with pytest.raises(InputError, match=rf"^the file big\.json is {MAX_JSON_BYTES + 1:,} bytes, more than the {MAX_JSON_BYTES:,} bytes lfud reads from a JSON file"):
        read_json(big, "the file big.json")

    class Refused(Exception):
        pass

    with pytest.raises(Refused, match="is 13 bytes, more than the 10"):  # the caller's error class and bound
        read_json(tmp_path / "ok.json", "x", max_bytes=10, error=Refused)
    fifo = tmp_path / "fifo.json"  # no honest size: read to one byte past the bound at most
    os.mkfifo(fifo)
    import threading

    writer = threading.Thread(target=lambda: fifo.write_bytes(b" " * 100 + b"1"))
    writer.start()
    with pytest.raises(InputError, match="is more than 10 bytes"):
        read_json(fifo, "x", max_bytes=10)
    writer.join(timeout=5)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError):  # the callers word invalid JSON in their own terms
        read_json(tmp_path / "bad.json", "x")


def test_a_path_read_from_a_file_must_stay_inside_its_folder(tmp_path):
    base = tmp_path / "ds"
    (base / "sub").mkdir(parents=True)
    (base / "sub" / "f.npz").write_bytes(b"")
    assert contained_path(base, "sub/f.npz", "x") == base / "sub" / "f.npz"
    assert contained_path(base, "sub/later.npz", "x") == base / "sub" / "later.npz"  # need not exist
    outside = tmp_path / "secret.npz"
    outside.write_bytes(b"")
    os.symlink(outside, base / "sub" / "link.npz")
    os.symlink(tmp_path, base / "up")
    for value, why in [(str(outside), "relative to it and without '..'"), ("../secret.npz", "without '..'"), ("sub/../../secret.npz", "without '..'"),
                       ("sub/link.npz", "leads outside .* symbolic link"), ("up/secret.npz", "leads outside"), ("", "non-empty string"), (3, "non-empty string")]:
        with pytest.raises(InputError, match=rf"^meta\.json field 'f'.*{why}"):
            contained_path(base, value, "meta.json field 'f'")


def test_a_report_is_written_whole_or_not_at_all(tmp_path):
    stem = tmp_path / "results" / "bench_v1.5"  # a dot in the name is kept, not taken for a suffix
    write_report(stem, "| a |\n", {"hamming": np.float64(0.25), "labels": np.arange(3), "count": np.int64(2), "nan": float("nan")})
    assert (tmp_path / "results" / "bench_v1.5.md").read_text() == "| a |\n"
    written = json.loads((tmp_path / "results" / "bench_v1.5.json").read_text())
    assert written["hamming"] == 0.25 and written["labels"] == [0, 1, 2] and written["count"] == 2 and math.isnan(written["nan"])
    with pytest.raises(TypeError, match="object is not JSON serialisable"):
        write_report(stem, "new", {"bad": object()})
    assert (tmp_path / "results" / "bench_v1.5.md").read_text() == "| a |\n"  # the earlier report is untouched
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["bench_v1.5.json", "bench_v1.5.md"]
