"""Fuzz: session manifests (as `station sessions`, `process` and `--resume` read them)
and the frame files they name."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from station import frame_codec
from station.errors import SessionError
from station.session_index import summarise
from station.session_loader import load_session
from tests.fuzz.conftest import bounded_memory, one_line

JSON = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70),
              st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
              st.sampled_from(["000", "180", "views/000/a1_f00_depth.png", "../x", "/etc",
                               "complete", "in_progress", 0.0, 180.0, 1e308])),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12,
)


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real one-frame, two-view simulated session."""
    from typer.testing import CliRunner

    from station.cli.app import app
    from tests.faults.conftest import FAST

    root = tmp_path_factory.mktemp("template")
    result = CliRunner().invoke(app, ["scan", "--tree", "5", "--sim", "--no-process",
                                      "--sessions", str(root), *FAST,
                                      "--set", "scan.burst_frames=1"])
    assert result.exit_code == 0, result.stderr
    [session] = [p.parent for p in root.glob("tree-0005/*/manifest.json")]
    return session


@pytest.fixture(scope="module")
def work(template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy whose manifest each example rewrites (its frames are only ever read)."""
    session = tmp_path_factory.mktemp("work") / "tree-0005" / template.name
    shutil.copytree(template, session)
    return session


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _replace(node: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    node[path[0]] = _replace(node[path[0]], path[1:], value)
    return node


def _load_all_ways(session: Path) -> None:
    with bounded_memory():
        row = summarise(session)
        assert row.status in ("complete", "incomplete", "scanning", "killed", "damaged")
        if row.status == "damaged":
            one_line(SessionError(row.ended))
        try:
            loaded = load_session(session, verify_checksums=True)
            for label in loaded.accepted_views:
                view = loaded.read_view(label)
                assert np.isfinite(view.angle_deg)
            loaded.camera_params()
        except SessionError as exc:
            one_line(exc)


@given(data=st.data())
def test_manifest_with_one_part_replaced(template: Path, work: Path,
                                         data: st.DataObject) -> None:
    session = work
    manifest = json.loads((template / "manifest.json").read_text())
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(_paths(manifest)))
        manifest = _replace(manifest, path, data.draw(JSON))
    (session / "manifest.json").write_text(json.dumps(manifest))
    _load_all_ways(session)


@given(data=st.binary(max_size=400))
def test_manifest_of_any_bytes(work: Path, data: bytes) -> None:
    session = work
    (session / "manifest.json").write_bytes(data)
    _load_all_ways(session)


def _valid(kind: str) -> bytes:
    rng = np.random.default_rng(0)
    if kind == "color":
        return frame_codec.encode_color(rng.integers(0, 255, (1080, 1920, 3), dtype=np.uint8))
    return frame_codec.encode_depth(rng.uniform(500, 4500, (424, 512)).astype(np.float32))


VALID = {k: _valid(k) for k in ("color", "depth")}
DECODERS = {"color": frame_codec.decode_color, "depth": frame_codec.decode_depth,
            "ir": frame_codec.decode_ir}


def _png(width: int, height: int, depth: int) -> bytes:
    dtype = np.uint16 if depth == 16 else np.uint8
    small = np.zeros((max(1, min(height, 64)), max(1, min(width, 64))), dtype)
    _ok, buf = cv2.imencode(".png", small)
    data = bytearray(buf.tobytes())
    data[16:24] = width.to_bytes(4, "big") + height.to_bytes(4, "big")  # the header lies
    return bytes(data)


@given(kind=st.sampled_from(["color", "depth", "ir"]),
       source=st.sampled_from(["color", "depth"]),
       edits=st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 255)), max_size=6),
       cut=st.one_of(st.none(), st.integers(0, 400_000)))
def test_frame_files_mutated(kind: str, source: str, edits: list[tuple[int, int]],
                             cut: int | None) -> None:
    data = bytearray(VALID[source])
    for pos, byte in edits:
        data[pos % len(data)] = byte
    _decode(kind, bytes(data[:cut] if cut is not None else data))


@given(kind=st.sampled_from(["color", "depth", "ir"]),
       data=st.one_of(st.binary(max_size=300),
                      st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1),
                                st.sampled_from([8, 16])).map(lambda t: _png(*t))))
def test_frame_files_of_any_bytes(kind: str, data: bytes) -> None:
    _decode(kind, data)


def _decode(kind: str, data: bytes) -> None:
    with bounded_memory(64 * 1024 * 1024):
        try:
            image = DECODERS[kind](data)
        except frame_codec.FrameDecodeError as exc:
            one_line(exc)
            return
    expected = (1080, 1920, 3) if kind == "color" else (424, 512)
    assert image.shape == expected
