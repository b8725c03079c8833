"""Text point tables (XYZ, CSV, ASCII PLY/PCD bodies) read in chunks, thinned as they go.

The file is never read whole: 4 MB of lines at a time, every `stride`-th data line kept,
so a 40 MB text cloud costs its kept rows in memory, not the text.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from station.cloud_errors import CloudFileError

CHUNK_BYTES = 4 * 1024 * 1024
MAX_LINE_BYTES = 64 * 1024  # no line of a point table is this long
COMMENTS = (b"#", b"//")


def _chunks(path: Path, offset: int) -> Iterator[tuple[int, list[bytes]]]:
    """(number of the first line, complete lines) per chunk of the file from `offset`."""
    with path.open("rb") as fh:
        fh.seek(offset)
        rest = b""
        line_no = 1
        while True:
            block = fh.read(CHUNK_BYTES)
            if not block:
                break
            block = rest + block
            cut = block.rfind(b"\n")
            if cut < 0:
                if len(block) > MAX_LINE_BYTES:
                    raise CloudFileError(f"cloud file {path}: a line is over "
                                         f"{MAX_LINE_BYTES // 1024} kB: not a point table")
                rest = block
                continue
            lines = block[:cut].split(b"\n")
            rest = block[cut + 1:]
            yield line_no, lines
            line_no += len(lines)
        if rest:
            yield line_no, [rest]


def _is_data(line: bytes) -> bool:
    s = line.strip()
    return bool(s) and not s.startswith(COMMENTS)


def _fields(line: bytes, separators: bool) -> list[str]:
    text = line.decode("utf-8", errors="replace")
    if separators:
        text = text.replace(",", " ").replace(";", " ")
    return text.split()


def _parse(lines: list[bytes], width: int, separators: bool, path: Path,
           first_no: list[int]) -> np.ndarray:
    """Rows of `width` numbers; a line that is not names its number."""
    text = b"\n".join(lines)
    if separators:
        text = text.replace(b",", b" ").replace(b";", b" ")
    flat = np.array([], dtype=np.float64)
    with contextlib.suppress(ValueError):  # not all numbers: the slow path finds the line
        flat = np.array(text.split(), dtype=np.float64)
    if flat.size == len(lines) * width:
        return flat.reshape(len(lines), width)
    rows = np.empty((len(lines), width))
    for i, line in enumerate(lines):  # slow path: rows of other widths, or bad text
        fields = _fields(line, separators)
        try:
            values = [float(v) for v in fields[:width]]
        except ValueError:
            raise CloudFileError(f"cloud file {path} line {first_no[i]}: not numbers: "
                                 f"{line[:60].decode('utf-8', 'replace')!r}") from None
        if len(values) < width:
            raise CloudFileError(f"cloud file {path} line {first_no[i]}: needs {width} "
                                 f"values, has {len(values)}")
        rows[i] = values
    return rows


def read_text_rows(path: Path, offset: int, width: int, count: int, stride: int,
                   separators: bool = False) -> np.ndarray:
    """The first `count` data lines after `offset` (every `stride`-th kept), `width`
    numbers each: the body of an ASCII PLY or PCD."""
    out: list[np.ndarray] = []
    seen = 0
    for line_no, lines in _chunks(path, offset):
        numbered = [(line_no + i, ln) for i, ln in enumerate(lines) if _is_data(ln)]
        numbered = numbered[:count - seen]
        start = (-seen) % stride
        kept = numbered[start::stride]
        seen += len(numbered)
        if kept:
            out.append(_parse([ln for _, ln in kept], width, separators, path,
                              [n for n, _ in kept]))
        if seen >= count:
            break
    return np.concatenate(out) if out else np.empty((0, width))


def read_text_table(path: Path, max_points: int) -> tuple[np.ndarray, int, int]:
    """(rows with x y z first (N, 3..6), points in the file (estimated), stride) of an
    XYZ/CSV/text cloud: header lines before the first numbers are skipped."""
    size = path.stat().st_size
    width = 0
    stride = 1
    seen = 0
    out: list[np.ndarray] = []
    for line_no, lines in _chunks(path, 0):
        data = [(line_no + i, ln) for i, ln in enumerate(lines) if _is_data(ln)]
        if not width:
            while data:
                number, line = data[0]
                values = _leading_numbers(_fields(line, True))
                if values:
                    if values < 3:
                        raise CloudFileError(f"cloud file {path} line {number}: needs x y z")
                    width = values
                    break
                data.pop(0)  # a header line
            if not width:
                continue
            # Thin while reading: the density of this first chunk estimates the total.
            chunk_bytes = sum(len(ln) + 1 for ln in lines)
            estimate = math.ceil(len(data) * size / max(chunk_bytes, 1))
            stride = max(1, -(-estimate // max_points))
        start = (-seen) % stride
        kept = data[start::stride]
        seen += len(data)
        if kept:
            out.append(_parse([ln for _, ln in kept], width, True, path, [n for n, _ in kept]))
    rows = np.concatenate(out) if out else np.empty((0, max(width, 3)))
    return rows[:, :6], seen, stride


def _leading_numbers(fields: list[str]) -> int:
    n = 0
    for value in fields:
        try:
            float(value)
        except ValueError:
            break
        n += 1
    return n
