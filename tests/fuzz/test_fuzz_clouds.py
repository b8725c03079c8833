"""Fuzz: PLY, PCD, XYZ and text clouds as `station process --cloud` reads them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from station.cloud_reader import CloudFileError, read_cloud_data
from station.ply_io import cloud_ply_bytes, mesh_ply_bytes
from tests.fuzz.conftest import bounded_memory, one_line

MAX_POINTS = 5000
PLY_TYPES = ["char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8",
             "float32", "float64", "bogus"]


def _check(path: Path) -> None:
    with bounded_memory():
        try:
            data = read_cloud_data(path, MAX_POINTS)
        except CloudFileError as exc:
            one_line(exc)
            return
    assert data.points.ndim == 2 and data.points.shape[1] == 3
    assert 0 < len(data.points) <= MAX_POINTS + 1
    assert np.isfinite(data.points).all()
    if data.colors is not None:
        assert data.colors.shape == data.points.shape and data.colors.dtype == np.uint8


def _mutate(data: bytes, edits: list[tuple[int, int]], cut: int | None) -> bytes:
    out = bytearray(data)
    for pos, byte in edits:
        if out:
            out[pos % len(out)] = byte
    return bytes(out[:cut] if cut is not None else out)


@st.composite
def ply_headers(draw: st.DrawFn) -> bytes:
    fmt = draw(st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian",
                                "binary_middle_endian"]))
    lines = ["ply", f"format {fmt} 1.0"]
    for _ in range(draw(st.integers(0, 3))):
        name = draw(st.sampled_from(["vertex", "face", "edge", "x"]))
        count = draw(st.one_of(st.integers(0, 50), st.sampled_from([10**9, 2**63, 2**64])))
        lines.append(f"element {name} {count}")
        for _ in range(draw(st.integers(0, 7))):
            if draw(st.booleans()):
                lines.append(f"property {draw(st.sampled_from(PLY_TYPES))} "
                             f"{draw(st.sampled_from(['x', 'y', 'z', 'red', 'green', 'blue']))}")
            else:
                lines.append(f"property list {draw(st.sampled_from(PLY_TYPES))} "
                             f"{draw(st.sampled_from(PLY_TYPES))} vertex_indices")
    lines.append("end_header")
    body = draw(st.one_of(st.binary(max_size=400),
                          st.lists(st.floats(width=32), max_size=60).map(
                              lambda v: " ".join(map(str, v)).encode())))
    return ("\n".join(lines) + "\n").encode() + body


@given(header=ply_headers())
def test_ply_of_any_header(header: bytes, tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("ply") / "c.ply"
    path.write_bytes(header)
    _check(path)


@given(n=st.integers(1, 300), colors=st.booleans(), mesh=st.booleans(),
       edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=8),
       cut=st.one_of(st.none(), st.integers(0, 6000)), seed=st.integers(0, 2**16))
def test_ply_mutated(n: int, colors: bool, mesh: bool, edits: list[tuple[int, int]],
                     cut: int | None, seed: int, tmp_path_factory) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3))
    if mesh:
        data = mesh_ply_bytes(pts, rng.integers(0, n, (n, 3)), (10, 20, 30) if colors else None)
    else:
        data = cloud_ply_bytes(pts, rng.integers(0, 255, (n, 3)) if colors else None)
    path = tmp_path_factory.mktemp("ply") / "c.ply"
    path.write_bytes(_mutate(data, edits, cut))
    _check(path)


@st.composite
def pcd_files(draw: st.DrawFn) -> bytes:
    fields = draw(st.lists(st.sampled_from(["x", "y", "z", "rgb", "rgba", "normal_x", "i"]),
                           min_size=0, max_size=6))
    n = len(fields)
    pick = st.sampled_from
    size = [str(draw(pick([1, 2, 4, 8, 3, 0, 99]))) for _ in range(draw(pick([n, n + 1])))]
    typ = [draw(pick(["F", "I", "U", "X", "f"])) for _ in range(n)]
    count = [str(draw(pick([1, 1, 1, 2, 0]))) for _ in range(n)]
    points = draw(st.one_of(st.integers(0, 60), pick([10**9, 2**64])))
    data = draw(pick(["ascii", "binary", "binary_compressed", "zip"]))
    header = (f"VERSION 0.7\nFIELDS {' '.join(fields)}\nSIZE {' '.join(size)}\n"
              f"TYPE {' '.join(typ)}\nCOUNT {' '.join(count)}\nWIDTH {points}\nHEIGHT 1\n"
              f"POINTS {points}\nDATA {data}\n")
    body = draw(st.one_of(st.binary(max_size=600), st.lists(
        st.floats(width=32), max_size=120).map(lambda v: "\n".join(map(str, v)).encode())))
    return header.encode() + body


@given(data=pcd_files())
def test_pcd(data: bytes, tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("pcd") / "c.pcd"
    path.write_bytes(data)
    _check(path)


NUMBER = st.one_of(st.floats(width=32).map(str), st.integers(-(10**5), 10**5).map(str),
                   st.sampled_from(["nan", "inf", "-inf", "1e400", "x", "", "0x10", "1,5"]))


@given(rows=st.lists(st.lists(NUMBER, min_size=0, max_size=7), max_size=60),
       sep=st.sampled_from([" ", ",", ";", "\t", ", "]),
       header=st.sampled_from(["", "x y z\n", "# comment\n", "//x\n"]),
       suffix=st.sampled_from([".xyz", ".txt", ".csv", ".pts", ".asc"]))
def test_text_clouds(rows: list[list[str]], sep: str, header: str, suffix: str,
                     tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("txt") / f"c{suffix}"
    path.write_text(header + "\n".join(sep.join(r) for r in rows))
    _check(path)


@given(data=st.binary(max_size=500), suffix=st.sampled_from([".ply", ".pcd", ".xyz", ".csv"]))
def test_any_bytes(data: bytes, suffix: str, tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("bin") / f"c{suffix}"
    path.write_bytes(data)
    _check(path)
