"""The cloud readers of `station process --cloud`: what they read agrees with what was
written, declared sizes are checked against the file, big clouds are thinned while read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from station.cloud_reader import CloudFileError, read_cloud_data
from station.ply_io import cloud_ply_bytes, mesh_ply_bytes

RNG = np.random.default_rng(3)
POINTS = RNG.normal(size=(500, 3))
COLORS = RNG.integers(0, 255, (500, 3)).astype(np.uint8)


def test_binary_ply_round_trip_and_thinning(tmp_path: Path) -> None:
    path = tmp_path / "c.ply"
    path.write_bytes(cloud_ply_bytes(POINTS, COLORS))
    data = read_cloud_data(path)
    assert np.allclose(data.points, POINTS, atol=1e-6) and (data.colors == COLORS).all()
    thinned = read_cloud_data(path, max_points=100)
    assert thinned.stride == 5 and thinned.declared == 500
    assert np.allclose(thinned.points, POINTS[::5], atol=1e-6)


def test_byte_colours_of_at_most_one_are_still_taken_for_0_1_colours(tmp_path: Path) -> None:
    # uint8 colours are returned as they are (no float round trip), except the old rule:
    # colours that all lie in 0-1 are scaled to 0-255, whatever their type.
    path = tmp_path / "c.ply"
    path.write_bytes(cloud_ply_bytes(POINTS, (COLORS > 127).astype(np.uint8)))
    data = read_cloud_data(path)
    assert data.colors is not None and data.colors.dtype == np.uint8
    assert np.array_equal(data.colors, (COLORS > 127).astype(np.uint8) * 255)


def test_mesh_ply_vertices_are_read(tmp_path: Path) -> None:
    path = tmp_path / "m.ply"
    path.write_bytes(mesh_ply_bytes(POINTS, np.zeros((3, 3), int), (1, 2, 3)))
    data = read_cloud_data(path)
    assert len(data.points) == 500 and (data.colors == [1, 2, 3]).all()


def test_ascii_and_big_endian_ply(tmp_path: Path) -> None:
    header = ("ply\nformat {fmt} 1.0\nelement vertex 3\nproperty double x\n"
              "property double y\nproperty double z\nelement face 1\n"
              "property list uchar int vertex_indices\nend_header\n")
    pts = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]])
    ascii_file = tmp_path / "a.ply"
    ascii_file.write_text(header.format(fmt="ascii") + "\n".join(
        " ".join(map(str, p)) for p in pts) + "\n3 0 1 2\n")
    assert np.array_equal(read_cloud_data(ascii_file).points, pts)
    big = tmp_path / "b.ply"
    big.write_bytes(header.format(fmt="binary_big_endian").encode() + pts.astype(">f8").tobytes()
                    + b"\x03" + np.array([0, 1, 2], ">i4").tobytes())
    assert np.array_equal(read_cloud_data(big).points, pts)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "ascii"])
def test_a_header_claiming_more_than_the_file_holds(fmt: str, tmp_path: Path) -> None:
    path = tmp_path / "liar.ply"
    path.write_bytes(f"ply\nformat {fmt} 1.0\nelement vertex 1000000000\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n".encode() + bytes(120))
    with pytest.raises(CloudFileError, match="declares 1000000000 vertices"):
        read_cloud_data(path)


def test_truncated_binary_ply(tmp_path: Path) -> None:
    path = tmp_path / "cut.ply"
    path.write_bytes(cloud_ply_bytes(POINTS)[:-7])
    with pytest.raises(CloudFileError, match="truncated"):
        read_cloud_data(path)


@pytest.mark.parametrize(("ascii", "compressed"), [(False, False), (True, False),
                                                   (False, True)])
def test_pcd_as_open3d_writes_it(ascii: bool, compressed: bool, tmp_path: Path) -> None:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(POINTS)
    cloud.colors = o3d.utility.Vector3dVector(COLORS / 255.0)
    path = tmp_path / "c.pcd"
    o3d.io.write_point_cloud(str(path), cloud, write_ascii=ascii, compressed=compressed)
    data = read_cloud_data(path)
    assert np.allclose(data.points, POINTS, atol=1e-5)
    assert np.abs(data.colors.astype(int) - COLORS).max() <= 1


def test_pcd_claiming_more_points_than_it_holds(tmp_path: Path) -> None:
    path = tmp_path / "liar.pcd"
    path.write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                     b"WIDTH 1000000000\nHEIGHT 1\nPOINTS 1000000000\nDATA binary\n"
                     + bytes(48))
    with pytest.raises(CloudFileError, match="declares 1000000000 points"):
        read_cloud_data(path)


def test_text_cloud_with_header_colours_and_thinning(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    rows = np.hstack([POINTS, COLORS / 255.0])
    path.write_text("x,y,z,r,g,b\n" + "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows))
    data = read_cloud_data(path)
    assert np.allclose(data.points, POINTS, atol=1e-5)
    assert np.abs(data.colors.astype(int) - COLORS).max() <= 1
    thinned = read_cloud_data(path, max_points=50)
    assert 40 <= len(thinned.points) <= 60 and thinned.stride > 1


def test_text_line_that_is_not_numbers_is_named(tmp_path: Path) -> None:
    path = tmp_path / "c.xyz"
    path.write_text("1 2 3\n4 5 6\n7 eight 9\n")
    with pytest.raises(CloudFileError, match="line 3: not numbers"):
        read_cloud_data(path)
