"""PLY clouds read by hand: the header checked against the file's size before anything is
allocated, the vertex block of a binary file mapped (numpy.memmap) and sampled in place.

A header that claims more vertices than the file can hold (10^9 in 244 bytes) is refused
at once; a cloud larger than `max_points` is thinned while reading by keeping every k-th
vertex, so only the kept rows are ever copied into memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.cloud_errors import CloudFileError
from station.cloud_text_reader import read_text_rows

MAX_HEADER_BYTES = 64 * 1024
_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_COLOR_NAMES = (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue"),
                ("r", "g", "b"))


@dataclass
class PlyElement:
    name: str
    count: int
    properties: list[tuple[str, str]]  # (name, numpy type); lists: ("name", "list:u1:i4")

    @property
    def has_lists(self) -> bool:
        return any(t.startswith("list:") for _, t in self.properties)


@dataclass
class PlyHeader:
    fmt: str  # ascii / binary_little_endian / binary_big_endian
    elements: list[PlyElement]
    data_offset: int  # bytes from the file's start to the first element's data


@dataclass
class CloudData:
    points: np.ndarray  # (N, 3) float64
    colors: np.ndarray | None  # (N, 3) uint8
    declared: int  # points the file holds
    stride: int  # 1 = every point kept


def parse_ply_header(path: Path, head: bytes) -> PlyHeader:
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise CloudFileError(f"cloud file {path} is not a PLY file (no 'ply' ... 'end_header')")
    newline = head.find(b"\n", end)
    if newline < 0:
        raise CloudFileError(f"cloud file {path}: the PLY header does not end")
    try:
        lines = head[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise CloudFileError(f"cloud file {path}: the PLY header is not ASCII text") from None
    fmt = None
    elements: list[PlyElement] = []
    for number, raw in enumerate(lines[1:], start=2):
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        bad = CloudFileError(f"cloud file {path}: PLY header line {number} is not valid: "
                             f"{raw[:60]!r}")
        if words[0] == "format":
            if len(words) != 3 or words[1] not in _FORMATS:
                raise bad
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise bad
            elements.append(PlyElement(words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                raise bad
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _TYPES or words[3] not in _TYPES:
                    raise bad
                elements[-1].properties.append(
                    (words[4], f"list:{_TYPES[words[2]]}:{_TYPES[words[3]]}"))
            elif len(words) == 3 and words[1] in _TYPES:
                elements[-1].properties.append((words[2], _TYPES[words[1]]))
            else:
                raise bad
        else:
            raise bad
    if fmt is None:
        raise CloudFileError(f"cloud file {path}: the PLY header has no format line")
    return PlyHeader(fmt, elements, newline + 1)


def _vertex_element(path: Path, header: PlyHeader) -> tuple[PlyElement, int]:
    """The vertex element and the byte offset of its data (binary files)."""
    offset = header.data_offset
    for element in header.elements:
        if element.name == "vertex":
            names = [n for n, _ in element.properties]
            if not {"x", "y", "z"} <= set(names):
                raise CloudFileError(f"cloud file {path}: the PLY vertices have no x y z")
            if element.has_lists:
                raise CloudFileError(f"cloud file {path}: PLY vertices with list properties "
                                     "are not supported")
            return element, offset
        if element.count == 0:
            continue
        if header.fmt == "ascii" or element.has_lists:
            raise CloudFileError(f"cloud file {path}: the PLY element {element.name} comes "
                                 "before the vertices; put the vertices first")
        offset += element.count * _row_dtype(element, _FORMATS[header.fmt]).itemsize
    raise CloudFileError(f"cloud file {path}: the PLY file has no vertex element")


def _row_dtype(element: PlyElement, order: str) -> np.dtype:
    return np.dtype([(f"{i}_{n}", order + t) for i, (n, t) in enumerate(element.properties)])


def _colors_of(names: list[str], columns: dict[str, np.ndarray]) -> np.ndarray | None:
    for triple in _COLOR_NAMES:
        if set(triple) <= set(names):
            if all(columns[n].dtype == np.uint8 for n in triple):
                c8 = np.stack([columns[n] for n in triple], axis=1)
                if c8.size and c8.max() > 1:  # the usual case: no float round trip
                    return c8
            c = np.stack([columns[n].astype(np.float64) for n in triple], axis=1)
            finite = c[np.isfinite(c)]
            if finite.size and finite.max() <= 1.0:  # float colours in 0-1
                c = c * 255.0
            return np.clip(np.nan_to_num(c), 0, 255).astype(np.uint8)
    return None


def read_ply(path: Path, max_points: int) -> CloudData:
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(MAX_HEADER_BYTES)
    header = parse_ply_header(path, head)
    vertex, offset = _vertex_element(path, header)
    names = [n for n, _ in vertex.properties]
    if vertex.count == 0:
        raise CloudFileError(f"cloud file {path} holds no points (element vertex 0)")
    if header.fmt == "ascii":
        return _read_ascii(path, header, vertex, size, max_points)
    dtype = _row_dtype(vertex, _FORMATS[header.fmt])
    needed = offset + vertex.count * dtype.itemsize
    if needed > size:
        raise CloudFileError(
            f"cloud file {path}: the PLY header declares {vertex.count} vertices "
            f"({needed} bytes) but the file has {size} bytes: it is truncated or damaged"
        )
    stride = max(1, -(-vertex.count // max_points))
    rows = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=(vertex.count,))
    kept = np.array(rows[::stride])  # copies only the kept rows
    del rows
    columns = {n: kept[f"{i}_{n}"] for i, n in enumerate(names)}
    points = np.stack([columns[a].astype(np.float64) for a in "xyz"], axis=1)
    return CloudData(points, _colors_of(names, columns), vertex.count, stride)


def _read_ascii(path: Path, header: PlyHeader, vertex: PlyElement, size: int,
                max_points: int) -> CloudData:
    # Every value takes at least two bytes (a digit and a separator).
    if vertex.count * len(vertex.properties) * 2 > size - header.data_offset:
        raise CloudFileError(
            f"cloud file {path}: the PLY header declares {vertex.count} vertices but the file "
            f"has only {size} bytes: it is truncated or damaged"
        )
    stride = max(1, -(-vertex.count // max_points))
    names = [n for n, _ in vertex.properties]
    data = read_text_rows(path, header.data_offset, len(names), vertex.count, stride)
    if len(data) * stride < vertex.count - stride + 1:
        raise CloudFileError(f"cloud file {path}: the PLY header declares {vertex.count} "
                             f"vertices; the file holds fewer")
    columns = {n: data[:, i] for i, n in enumerate(names)}
    points = data[:, [names.index(a) for a in "xyz"]]
    return CloudData(points, _colors_of(names, columns), vertex.count, stride)
