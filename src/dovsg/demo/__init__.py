"""The demo (``make demo`` / ``dovsg demo``): a simulated room, scanned and mapped, changed
before a two-task instruction, the tasks executed with memory updates, and a run folder with
the report, pictures and a rerun recording. See :mod:`dovsg.demo.pipeline`."""

from dovsg.demo.pipeline import STAGES, DemoOptions, LogListener, StageListener, run_demo

__all__ = ["STAGES", "DemoOptions", "LogListener", "StageListener", "run_demo"]
