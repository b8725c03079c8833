"""The operator's verdict after processing: one glance, then the details."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.console import Console
from rich.panel import Panel

if TYPE_CHECKING:
    from station.process_outcome import ProcessOutcome

STYLE = {"ok": "green", "check": "yellow", "fail": "red"}
WORD = {"ok": "OK", "check": "CHECK", "fail": "FAIL"}


def show_verdict(console: Console, outcome: ProcessOutcome) -> None:
    level = outcome.verdict_level
    lines = [f"[bold {STYLE[level]}]{WORD[level]}[/]: {outcome.verdict}"]
    if outcome.flagged_points:
        lines.append(f"[{STYLE['check']}]{outcome.flagged_points} pruning point(s) flagged: "
                     "not for unattended cutting (see flags in pruning_points.json)[/]")
    lines += [f"[dim]note:[/] {n}" for n in outcome.notes[:6]]
    lines.append(f"report: {outcome.out_dir / 'report.html'}")
    lines.append(f"pruning points: {outcome.out_dir / 'pruning_points.json'}")
    total = sum(v for k, v in outcome.timings_s.items() if "." not in k)
    lines.append(f"[dim]processed in {total:.2f} s[/]")
    title = f"tree {outcome.tree_id}" if outcome.tree_id is not None else "cloud"
    console.print(Panel("\n".join(lines), title=title, border_style=STYLE[level],
                        expand=False))
