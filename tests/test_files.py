"""lfud.files: a user's .npz is read array by array within a size bound; paths read from files stay inside their folder."""

from __future__ import annotations

import io
import os
import tracemalloc
import zipfile

import numpy as np
import pytest

from lfud.errors import InputError
from lfud.files import MAX_NPZ_BYTES, NpzArchive, contained_path, read_npz_arrays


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
        with pytest.raises(InputError, match=r"array 'short' cannot be read \(ValueError: EOF"):
            npz.read("short")
        with pytest.raises(InputError, match=r"array 'nope' is missing"):
            npz.read("nope")
    (tmp_path / "b.npz").write_bytes(path.read_bytes()[:-40])  # cut: the zip directory at the end is gone
    with pytest.raises(zipfile.BadZipFile):
        NpzArchive(tmp_path / "b.npz")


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
