"""The operator's report: a self-contained HTML page with a 3D view, and a static PNG."""

from station.report.html_report import render_report_html
from station.report.report_data import ReportData, ReportDataError
from station.report.static_views import render_static_png
from station.report.write_report import write_report

__all__ = ["ReportData", "ReportDataError", "render_report_html", "render_static_png",
           "write_report"]
