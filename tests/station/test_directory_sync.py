"""Every file written atomically is fsynced; its directory once per batch, not per file
(fileio/atomic_io.py): a scan's view, a results staging directory."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import pytest

from fileio import atomic_io
from station.burst_checks import check_burst
from station.config import load_config
from station.session_writer import SessionWriter
from tests.station.fakes import FakeCamera


@pytest.fixture
def fsyncs(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """Paths fsynced, by count (directories and files)."""
    seen: Counter[str] = Counter()
    real = os.fsync

    def spy(fd: int) -> None:
        seen[os.readlink(f"/proc/self/fd/{fd}")] += 1
        real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    return seen


def test_a_temporary_directory_is_not_synced_per_file(tmp_path: Path,
                                                      fsyncs: Counter[str]) -> None:
    staging = atomic_io.temporary_name(tmp_path / "results")
    staging.mkdir()
    for name in ("a.json", "b.json"):
        atomic_io.write_json_atomic(staging / name, {"x": 1})
    atomic_io.write_bytes_atomic(tmp_path / "c.bin", b"c")
    atomic_io.write_bytes_atomic(tmp_path / "d.bin", b"d", sync_dir=False)
    assert fsyncs[str(staging / "a.json")] == 0  # renamed: the temporary name was synced
    files = [k for k in fsyncs if ".tmp-" in Path(k).name]
    assert len(files) == 4 and all(fsyncs[f] == 1 for f in files)
    assert fsyncs[str(staging)] == 0
    assert fsyncs[str(tmp_path)] == 1  # c.bin only


def test_a_view_syncs_each_frame_and_its_directory_once(tmp_path: Path,
                                                        fsyncs: Counter[str]) -> None:
    writer = SessionWriter.create(tmp_path, 12, load_config().to_dict(), [0.0, 180.0],
                                  simulated=True)
    burst = FakeCamera().capture_burst(3)
    fsyncs.clear()
    record = writer.write_view(0.0, 0.0, 0.0, burst, check_burst(burst, 3, 0.1, 1.0), {})
    writer.close()
    view_dir = writer.directory / "views" / record["label"]
    frame_files = [k for k in fsyncs if Path(k).parent == view_dir]
    assert len(frame_files) == 9 and all(fsyncs[f] == 1 for f in frame_files)
    assert fsyncs[str(view_dir)] == 1


def test_results_sync_their_staging_directory_once(tmp_path: Path,
                                                   fsyncs: Counter[str]) -> None:
    from station.processing import process_cloud

    cloud = Path(__file__).resolve().parents[2] / "fixtures" / "tree12_merged.ply"
    out = tmp_path / "results"
    process_cloud(cloud, out)
    staging = [k for k in fsyncs if Path(k).name.startswith(".results.tmp-")]
    assert len(staging) == 1 and fsyncs[staging[0]] == 1  # once, before its rename
    # Each file once, by its final name inside the staging directory (deferred to the end
    # of the batch), before the staging directory's own sync.
    staged = {Path(k).name: n for k, n in fsyncs.items() if Path(k).parent == Path(staging[0])}
    assert set(staged) == {p.name for p in out.iterdir()}
    assert set(staged.values()) == {1}
    assert fsyncs[str(tmp_path)] == 1  # the rename into place
    assert (out / "result.json").is_file()


def test_deferred_syncs_wait_for_the_end_of_the_batch(tmp_path: Path,
                                                      fsyncs: Counter[str]) -> None:
    staging = atomic_io.temporary_name(tmp_path / "results")
    staging.mkdir()
    with atomic_io.deferred_file_syncs(staging):
        for name in ("a.json", "b.json", "c.json"):
            atomic_io.write_json_atomic(staging / name, {"x": name})
        atomic_io.write_bytes_atomic(tmp_path / "outside.bin", b"o")  # not deferred
        assert not any(Path(k).parent == staging for k in fsyncs)
        assert sum(1 for k in fsyncs if ".outside.bin.tmp-" in k) == 1
    assert all(fsyncs[str(staging / n)] == 1 for n in ("a.json", "b.json", "c.json"))
    assert fsyncs[str(staging)] == 0  # the directory is its writer's to sync
    atomic_io.write_json_atomic(staging / "d.json", {})  # after the block: synced at once
    assert sum(1 for k in fsyncs if ".d.json.tmp-" in k) == 1


def test_deferred_syncs_only_for_a_staging_directory(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not a temporary"), \
            atomic_io.deferred_file_syncs(tmp_path):
        pass


def test_a_failed_deferred_sync_is_a_storage_error(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    from fileio.errors import StorageError

    staging = atomic_io.temporary_name(tmp_path / "results")
    staging.mkdir()

    def failing(fd: int) -> None:
        raise OSError(errno.EIO, "Input/output error")

    with pytest.raises(StorageError, match="a.json: Input/output error"), \
            atomic_io.deferred_file_syncs(staging):
        atomic_io.write_json_atomic(staging / "a.json", {})
        monkeypatch.setattr(os, "fsync", failing)
    assert not atomic_io._deferred  # the batch is forgotten


def test_an_error_inside_the_batch_skips_the_syncs(tmp_path: Path,
                                                   fsyncs: Counter[str]) -> None:
    staging = atomic_io.temporary_name(tmp_path / "results")
    staging.mkdir()
    with pytest.raises(RuntimeError), atomic_io.deferred_file_syncs(staging):
        atomic_io.write_json_atomic(staging / "a.json", {})
        raise RuntimeError("the report failed")
    assert not fsyncs and not atomic_io._deferred
