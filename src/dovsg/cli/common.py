"""Shared CLI plumbing: stderr console, logging, config resolution, JSON output."""

from __future__ import annotations

import json
import logging
import sys
import warnings
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.logging import RichHandler

from dovsg.config import Config
from dovsg.fsutil import _json_default

err_console = Console(stderr=True)


def setup_logging(verbose: int = 0) -> None:
    level = logging.WARNING - 10 * min(verbose, 2)
    root = logging.getLogger()
    root.handlers[:] = [RichHandler(console=err_console, show_path=False, show_time=False)]
    root.setLevel(logging.INFO if level > logging.INFO else level)
    logging.getLogger("dovsg").setLevel(min(level, logging.INFO))
    logging.captureWarnings(True)
    warnings.simplefilter("default")


def resolve_config(ctx: typer.Context) -> Config:
    obj = ctx.find_root().obj or {}
    cfg = Config.load(obj["config_path"]) if obj.get("config_path") else Config()
    return cfg.apply_overrides(obj.get("overrides", []))


def emit_json(doc: Any) -> None:
    """The one JSON document a ``--json`` command writes to stdout."""
    sys.stdout.write(json.dumps(doc, indent=2, default=_json_default) + "\n")
    sys.stdout.flush()


def write_json_and_markdown(out: Path, doc: dict[str, Any], markdown: str) -> None:
    """Benchmark output: OUT (JSON) and OUT with a .md suffix beside it."""
    from dovsg.fsutil import atomic_write_json, atomic_write_text

    atomic_write_json(out, doc)
    atomic_write_text(out.with_suffix(".md"), markdown)
