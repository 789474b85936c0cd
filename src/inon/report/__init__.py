"""The report: every table beside the paper's numbers, charts, confusion matrices, training
curves, RGB-D thumbnails and the paper's Table III, as report.md and a self-contained
report.html in the results folder.

`build_report` is imported on first use (PEP 562), so that `inon report --help`, which imports
this package for `inon.report.cli`, loads neither matplotlib nor torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from inon.report.errors import ReportError

if TYPE_CHECKING:
    from inon.report.build import build_report

__all__ = ["ReportError", "build_report"]


def __getattr__(name: str) -> Any:
    if name == "build_report":
        from inon.report.build import build_report

        return build_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
