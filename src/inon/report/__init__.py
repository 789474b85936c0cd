"""The report: every table beside the paper's numbers, charts, confusion matrices, training
curves, RGB-D thumbnails and the paper's Table III, as report.md and a self-contained
report.html in the results folder."""

from inon.report.build import build_report
from inon.report.errors import ReportError

__all__ = ["ReportError", "build_report"]
