"""Run folders: every command that produces results records how they were produced.

runs/<run-id>/config.json   the resolved configuration
runs/<run-id>/run.json      command, arguments, git revision, machine, per-stage timings
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import dovsg
from dovsg.config import Config
from dovsg.fsutil import atomic_write_json


def git_revision(start: Path | None = None) -> str | None:
    """``<sha>`` (``+dirty`` when the tree has changes) of the checkout holding dovsg."""
    where = start or Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5
        )
        if sha.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def machine_info() -> dict[str, Any]:
    """The machine block every benchmark and run records (formats.md)."""
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "cores": os.cpu_count(),
        "load_avg": load,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "dovsg_version": dovsg.__version__,
        "git": git_revision(),
    }


def new_run_id(command: str) -> str:
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return f"{stamp}-{command}-{os.getpid() % 10000:04d}"


@dataclass
class RunRecorder:
    """Creates a run folder and records config, provenance and stage timings."""

    command: str
    config: Config
    runs_dir: Path = Path("runs")
    run_id: str = ""
    timings: dict[str, float] = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        self.run_id = self.run_id or new_run_id(self.command)
        self.path = Path(self.runs_dir) / self.run_id
        self.path.mkdir(parents=True, exist_ok=False)
        atomic_write_json(self.path / "config.json", self.config.to_dict())
        self._write_meta(status="running")

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
            self._write_meta(status="running")

    def _write_meta(self, status: str, extra: dict[str, Any] | None = None) -> None:
        atomic_write_json(
            self.path / "run.json",
            {
                "run_id": self.run_id,
                "command": self.command,
                "argv": sys.argv,
                "status": status,
                "machine": machine_info(),
                "timings_s": {k: round(v, 4) for k, v in self.timings.items()},
                "elapsed_s": round(time.perf_counter() - self.started, 4),
                **(extra or {}),
            },
        )

    def finish(self, status: str = "ok", extra: dict[str, Any] | None = None) -> Path:
        self._write_meta(status=status, extra=extra)
        return self.path
