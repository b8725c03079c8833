"""Writes the report into a results directory, each file atomically."""

from __future__ import annotations

from pathlib import Path

from fileio.atomic_io import write_bytes_atomic, write_text_atomic
from station.report.html_report import render_report_html
from station.report.report_data import ReportData
from station.report.static_views import render_static_png

HTML_NAME = "report.html"
PNG_NAME = "report.png"


def write_report(out_dir: Path, data: ReportData) -> tuple[Path, Path]:
    """Write report.html and report.png into out_dir (created if missing); their paths.
    The PNG is drawn once: the page embeds the same bytes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    png = render_static_png(data)
    html_path, png_path = out_dir / HTML_NAME, out_dir / PNG_NAME
    write_bytes_atomic(png_path, png)
    write_text_atomic(html_path, render_report_html(data, png=png))
    return html_path, png_path
