"""Run reports: the JSON document and its Markdown rendering (see :mod:`.run_report`)."""

from dovsg.report.run_report import (
    SCHEMA,
    check_report,
    detected_changes,
    overall_status,
    report_markdown,
    task_outcomes,
    write_report,
)

__all__ = [
    "SCHEMA",
    "check_report",
    "detected_changes",
    "overall_status",
    "report_markdown",
    "task_outcomes",
    "write_report",
]
