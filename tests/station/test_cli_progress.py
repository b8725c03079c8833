"""The processing spinner: rich's on a terminal, nothing (and no refresh thread) elsewhere."""

from __future__ import annotations

import io
import threading

import pytest
from rich.console import Console

from station.cli import common


def test_no_spinner_and_no_thread_when_stderr_is_not_a_terminal(
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = io.StringIO()
    monkeypatch.setattr(common, "err_console", Console(file=out, force_terminal=False))
    before = threading.active_count()
    with common.progress_status("processing") as status:
        status.update("tree: skeleton")
        assert threading.active_count() == before
    assert out.getvalue() == ""


def test_rich_spinner_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    out = io.StringIO()
    monkeypatch.setattr(common, "err_console", Console(file=out, force_terminal=True))
    with common.progress_status("processing") as status:
        status.update("tree: skeleton")
        assert type(status).__name__ == "Status"
