"""The orchard view: one row per tree from the results under a sessions root.

orchard.csv for tools and orchard.html for people (the same rows, sortable, each tree
linked to its report, the trees that need a second look first). Reads only result and
manifest files; never runs the pipeline. The HTML is self-contained (no network).
"""

from __future__ import annotations

import csv
import html
import io
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from fileio.atomic_io import write_bytes_atomic
from station.batch_runs import DEFAULT_RESULTS
from station.errors import StationError
from station.session_index import find_session_dirs
from station.session_manifest import MANIFEST_NAME

CSV_NAME = "orchard.csv"
HTML_NAME = "orchard.html"
# Second look first: FAIL, then no usable result, then CHECK, then OK.
LEVEL_ORDER = {"fail": 0, "error": 1, "unprocessed": 1, "check": 2, "ok": 3}


@dataclass
class TreeRow:
    tree_id: str
    session: str  # relative to the root
    time_utc: str
    verdict: str  # ok / check / fail / unprocessed / error
    reasons: str
    primaries: int | None
    pruning_points: int | None
    registration: str
    max_ball_residual_mm: float | None
    flags: str  # ';'-separated
    report: str  # relative path of report.html, or ""


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _row(root: Path, session: Path, older: int) -> TreeRow:
    manifest = _read_json(session / MANIFEST_NAME) or {}
    tree = manifest.get("tree_id")
    flags = []
    if older:
        flags.append(f"{older} older session{'s' if older > 1 else ''}")
    if manifest.get("simulated"):
        flags.append("simulated")
    if manifest.get("status") not in (None, "complete"):
        flags.append(f"session {manifest.get('status')}")
    result = _read_json(session / DEFAULT_RESULTS / "result.json")
    rel = session.relative_to(root).as_posix() if session != root else "."
    base = dict(tree_id=str(tree) if tree is not None else rel, session=rel,
                time_utc=str(manifest.get("created_utc", "")))
    if result is None or "outcome" not in result:
        return TreeRow(**base, verdict="unprocessed", reasons="no results: run station process",
                       primaries=None, pruning_points=None, registration="", flags="; ".join(
                           flags), max_ball_residual_mm=None, report="")
    out = result["outcome"]
    from station import __version__

    version = (result.get("software") or {}).get("version")
    if version != __version__:
        flags.append(f"processed by {version}")
    residual = out.get("max_ball_residual_m")
    report = session / DEFAULT_RESULTS / "report.html"
    return TreeRow(
        **base, verdict=str(out.get("verdict_level", "error")), reasons=str(out.get("verdict", "")),
        primaries=out.get("primaries"), pruning_points=out.get("pruning_points"),
        registration=str(out.get("registration", "")),
        max_ball_residual_mm=None if residual is None else round(float(residual) * 1000, 2),
        flags="; ".join(flags),
        report=report.relative_to(root).as_posix() if report.is_file() else "")


def orchard_rows(root: Path) -> list[TreeRow]:
    """One row per tree: its latest session (sessions without a tree id: one row each)."""
    root = Path(root)
    if not root.is_dir():
        raise StationError(f"{root} is not a directory")
    sessions = find_session_dirs(root)
    if not sessions:
        raise StationError(f"{root} holds no session (no manifest.json below it)")
    by_tree: dict[str, list[tuple[str, Path]]] = {}
    for s in sessions:
        manifest = _read_json(s / MANIFEST_NAME) or {}
        tree = manifest.get("tree_id")
        key = f"tree:{tree}" if tree is not None else f"path:{s}"
        by_tree.setdefault(key, []).append((str(manifest.get("created_utc", "")), s))
    rows = []
    for found in by_tree.values():
        found.sort()
        rows.append(_row(root, found[-1][1], len(found) - 1))
    rows.sort(key=lambda r: (LEVEL_ORDER.get(r.verdict, 1), _tree_sort(r.tree_id), r.session))
    return rows


def _tree_sort(tree_id: str) -> tuple[int, str]:
    return (int(tree_id), "") if tree_id.isdigit() else (1 << 30, tree_id)


COLUMNS = [f for f in TreeRow.__dataclass_fields__ if f != "report"]


def orchard_csv(rows: list[TreeRow]) -> bytes:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[*COLUMNS, "report"], lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in asdict(r).items()})
    return buf.getvalue().encode()


_STYLE = """body{font:14px system-ui,sans-serif;margin:1.5em}table{border-collapse:collapse}
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:left;vertical-align:top}
th{background:#eee;cursor:pointer;user-select:none}th:after{content:" \\2195";color:#999}
.fail,.error,.unprocessed{background:#fdd}.check{background:#ffd}.ok{background:#dfd}"""
# Click a header to sort by it (numbers as numbers); click again to reverse.
_SCRIPT = """document.querySelectorAll("th").forEach((th,i)=>th.onclick=()=>{
const b=th.closest("table").tBodies[0],r=[...b.rows],d=th.dataset.d=th.dataset.d==="a"?"d":"a";
const v=x=>{const t=x.cells[i].dataset.k??x.cells[i].textContent;return t!==""&&!isNaN(t)?+t:t};
r.sort((x,y)=>{const p=v(x),q=v(y);return(p>q?1:p<q?-1:0)*(d==="a"?1:-1)});
r.forEach(x=>b.appendChild(x))});"""


def orchard_html(rows: list[TreeRow], title: str) -> bytes:
    esc = html.escape
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.verdict] = counts.get(r.verdict, 0) + 1
    summary = ", ".join(f"{n} {level.upper()}" for level, n in
                        sorted(counts.items(), key=lambda kv: LEVEL_ORDER.get(kv[0], 1)))
    head = "".join(f"<th>{esc(c.replace('_', ' '))}</th>" for c in COLUMNS)
    body = []
    for order, r in enumerate(rows):
        cells = []
        for c in COLUMNS:
            value = getattr(r, c)
            text = "" if value is None else str(value)
            if c == "tree_id" and r.report:
                cell = f'<a href="{esc(r.report, quote=True)}">{esc(text)}</a>'
            elif c == "verdict":
                cell = esc(text.upper())
            else:
                cell = esc(text)
            key = f' data-k="{LEVEL_ORDER.get(r.verdict, 1)}.{order:06d}"' if c == "verdict" else ""
            cells.append(f"<td{key}>{cell}</td>")
        body.append(f'<tr class="{esc(r.verdict)}">{"".join(cells)}</tr>')
    page = (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{esc(title)}</title><style>{_STYLE}</style></head><body>"
            f"<h1>{esc(title)}</h1><p>{len(rows)} trees: {esc(summary)}. Trees that need a "
            "second look come first; click a column to sort.</p>"
            f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
            f"<script>{_SCRIPT}</script></body></html>\n")
    return page.encode()


def write_orchard(root: Path, out_dir: Path | None = None) -> tuple[Path, Path, list[TreeRow]]:
    """orchard.csv and orchard.html in out_dir (default: the root). Links in the HTML are
    relative to where it is written."""
    root = Path(root)
    out = Path(out_dir) if out_dir is not None else root
    rows = orchard_rows(root)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"cannot create {out}: {exc.strerror}") from None
    linked = [TreeRow(**{**asdict(r), "report": _relink(root, out, r.report)}) for r in rows]
    write_bytes_atomic(out / CSV_NAME, orchard_csv(rows))
    write_bytes_atomic(out / HTML_NAME, orchard_html(linked, f"Orchard: {root.resolve().name}"))
    return out / CSV_NAME, out / HTML_NAME, rows


def _relink(root: Path, out: Path, report: str) -> str:
    if not report:
        return ""
    return Path(os.path.relpath((root / report).resolve(), out.resolve())).as_posix()
