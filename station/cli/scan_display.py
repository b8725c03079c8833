"""What the operator sees during a scan: each step, each check's verdict, the outcome."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.panel import Panel
from rich.status import Status
from rich.table import Table

from station.burst_checks import CheckResult
from station.cli.common import resume_command
from station.scan_controller import ScanOutcome


class RichScanDisplay:
    """A ScanObserver that draws on the terminal (stderr: stdout carries the path)."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self._status: Status | None = None

    def _clear(self) -> None:
        if self._status is not None:
            self._status.stop()
            self._status = None

    def step(self, text: str) -> None:
        self._clear()
        if self.console.is_terminal:
            self._status = self.console.status(f"{escape(text)} ...")
            self._status.start()
        else:
            self.console.print(f"[dim]…[/] {escape(text)}")

    def step_done(self, text: str) -> None:
        self._clear()
        self.console.print(f"[green]✔[/] {escape(text)}", soft_wrap=True)

    def warning(self, text: str) -> None:
        self._clear()
        self.console.print(f"[yellow]![/] {escape(text)}")

    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None:
        self._clear()
        if all(r.passed for r in results):
            depth = next((r.value for r in results if r.name == "valid_depth_fraction"), None)
            extra = f", depth on {depth:.0%} of pixels" if depth is not None else ""
            self.console.print(
                f"[green]✔[/] view {label} burst {attempt}: all {len(results)} checks "
                f"passed{extra}"
            )
            return
        table = Table(title=f"view {label}, burst {attempt}", title_justify="left",
                      show_edge=False, pad_edge=False)
        table.add_column("check")
        table.add_column("verdict")
        table.add_column("detail", overflow="fold")
        for r in results:
            verdict = "[green]pass[/]" if r.passed else "[bold red]FAIL[/]"
            table.add_row(r.name, verdict, escape(r.detail))
        self.console.print(table)

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        size = sum(f[k]["bytes"] for f in record["frames"] for k in ("color", "depth", "ir"))
        self.console.print(
            f"[green]✔[/] view {label} stored: {len(record['frames'])} frames, "
            f"{size / 1e6:.1f} MB"
        )

    def outcome(self, outcome: ScanOutcome) -> None:
        self._clear()
        style = "green" if outcome.ok else ("yellow" if outcome.outcome == "interrupted"
                                             else "red")
        lines = [
            f"[bold]{outcome.outcome.upper()}[/]: {escape(outcome.reason)}",
            f"views captured: {', '.join(outcome.captured) or 'none'}",
        ]
        if outcome.missing:
            lines.append(f"views missing: {', '.join(outcome.missing)} "
                         f"({escape(resume_command(outcome.session_dir, outcome.simulated))})")
        lines.append(f"session: {escape(str(outcome.session_dir))}")
        self.console.print(Panel("\n".join(lines), title="scan", border_style=style,
                                 expand=False))
