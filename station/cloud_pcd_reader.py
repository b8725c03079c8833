"""PCD clouds (PCL's format) read by hand, the header checked against the file's size.

ascii and binary bodies are read here (binary: one numpy.memmap, every k-th row kept);
binary_compressed (LZF) goes to Open3D once its declared sizes are checked and bounded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from station.cloud_errors import CloudFileError
from station.cloud_ply_reader import CloudData
from station.cloud_text_reader import read_text_rows

MAX_HEADER_BYTES = 64 * 1024
MAX_LZF_RATIO = 200  # LZF never compresses real clouds this far: a bigger claim is damage
_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
          ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def _header(path: Path, head: bytes) -> tuple[dict[str, list[str]], int]:
    fields: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = head.find(b"\n", pos)
        if end < 0:
            raise CloudFileError(f"cloud file {path}: the PCD header has no DATA line")
        try:
            line = head[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise CloudFileError(f"cloud file {path}: the PCD header is not ASCII") from None
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        fields[key.upper()] = values
        if key.upper() == "DATA":
            return fields, pos


def _int(path: Path, fields: dict[str, list[str]], key: str) -> int:
    values = fields.get(key, [])
    if len(values) != 1 or not values[0].isdigit():
        raise CloudFileError(f"cloud file {path}: the PCD header's {key} is not a count")
    return int(values[0])


def read_pcd(path: Path, max_points: int) -> CloudData:
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(MAX_HEADER_BYTES)
    fields, offset = _header(path, head)
    names = fields.get("FIELDS", [])
    n = len(names)
    sizes, types = fields.get("SIZE", []), fields.get("TYPE", [])
    counts = fields.get("COUNT", ["1"] * n)
    if not {"x", "y", "z"} <= set(names) or not n == len(sizes) == len(types) == len(counts):
        raise CloudFileError(f"cloud file {path}: the PCD header needs FIELDS x y z with "
                             "a SIZE, TYPE and COUNT for each")
    if not all(c.isdigit() and 1 <= int(c) <= 64 for c in [*counts, *sizes]):
        raise CloudFileError(f"cloud file {path}: the PCD header's SIZE/COUNT are not valid")
    try:
        dtype = np.dtype([(f"{i}_{name}", "<" + _TYPES[(t.upper(), int(s))], (int(c),))
                          for i, (name, s, t, c) in enumerate(zip(names, sizes, types, counts,
                                                          strict=True))])
    except KeyError:
        raise CloudFileError(f"cloud file {path}: the PCD header has an unknown TYPE/SIZE"
                             ) from None
    points_n = _int(path, fields, "POINTS") if "POINTS" in fields else (
        _int(path, fields, "WIDTH") * _int(path, fields, "HEIGHT"))
    if points_n == 0:
        raise CloudFileError(f"cloud file {path} holds no points (POINTS 0)")
    data = (fields.get("DATA") or [""])[0].lower()
    stride = max(1, -(-points_n // max_points))
    body = size - offset
    if data == "binary":
        if points_n * dtype.itemsize > body:
            raise CloudFileError(
                f"cloud file {path}: the PCD header declares {points_n} points "
                f"({points_n * dtype.itemsize} bytes) but the file has {body} after its header"
            )
        rows = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=(points_n,))
        kept = np.array(rows[::stride])
        del rows
        columns = {name: kept[f"{i}_{name}"][:, 0] for i, name in enumerate(names)}
    elif data == "ascii":
        if points_n * n * 2 > body:
            raise CloudFileError(f"cloud file {path}: the PCD header declares {points_n} "
                                 f"points but the file has only {size} bytes")
        width = sum(int(c) for c in counts)
        table = read_text_rows(path, offset, width, points_n, stride)
        starts = np.cumsum([0, *[int(c) for c in counts]])[:-1]
        columns = {name: table[:, starts[i]] for i, name in enumerate(names)}
    elif data == "binary_compressed":
        return _compressed(path, head, offset, points_n, dtype.itemsize)
    else:
        raise CloudFileError(f"cloud file {path}: PCD DATA {data!r} is not ascii, binary or "
                             "binary_compressed")
    points = np.stack([np.asarray(columns[a], dtype=np.float64) for a in "xyz"], axis=1)
    colors = None
    if "rgb" in names or "rgba" in names:
        name = "rgb" if "rgb" in names else "rgba"
        packed = np.nan_to_num(np.asarray(columns[name]))
        declared_float = types[names.index(name)].upper() == "F"  # PCL packs rgb in a float
        as_int = (packed.astype(np.float32).view(np.uint32) if declared_float
                  else np.clip(packed, 0, 2**32 - 1).astype(np.uint32))
        colors = np.stack([(as_int >> 16) & 255, (as_int >> 8) & 255, as_int & 255],
                          axis=1).astype(np.uint8)
    return CloudData(points, colors, points_n, stride)


def _compressed(path: Path, head: bytes, offset: int, points_n: int,
                row_bytes: int) -> CloudData:
    sizes = head[offset:offset + 8]
    if len(sizes) < 8:
        raise CloudFileError(f"cloud file {path}: the compressed PCD body is missing")
    compressed = int.from_bytes(sizes[:4], "little")
    uncompressed = int.from_bytes(sizes[4:], "little")
    body = path.stat().st_size - offset - 8
    if (uncompressed != points_n * row_bytes or compressed > body
            or uncompressed > MAX_LZF_RATIO * max(compressed, 1)):
        raise CloudFileError(f"cloud file {path}: the compressed PCD's sizes do not match its "
                             f"header ({points_n} points): it is damaged")
    import open3d as o3d

    pcd = o3d.io.read_point_cloud(str(path), format="pcd", remove_nan_points=False,
                                  remove_infinite_points=False)
    points = np.asarray(pcd.points, dtype=float)
    if len(points) == 0:
        raise CloudFileError(f"cloud file {path} could not be read or holds no points")
    colors = None
    if pcd.has_colors():
        colors = np.clip(np.asarray(pcd.colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return CloudData(points, colors, len(points), 1)
