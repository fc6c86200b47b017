"""The benchmark output contract (formats.md): JSON with machine + config, Markdown beside it.

Every ``dovsg bench NAME --json OUT`` builds its results dict, then calls :func:`write_bench`.
"""

from __future__ import annotations

import resource
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json, atomic_write_text
from dovsg.runs import machine_info


def peak_rss_mb() -> float:
    """Peak resident memory of this process (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_document(name: str, results: dict[str, Any], config: Config) -> dict[str, Any]:
    return {"benchmark": name, **results, "machine": machine_info(), "config": config.to_dict()}


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def fmt(v: Any) -> str:
        if v is None:
            return "n/a"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_bench(out: Path, doc: dict[str, Any], markdown: str) -> tuple[Path, Path]:
    """Write OUT (JSON) and OUT.md; the Markdown gets the machine line appended."""
    m = doc.get("machine", {})
    footer = (
        f"\n_machine: {m.get('cores')} cores, load {m.get('load_avg')}, python {m.get('python')}, "
        f"dovsg {m.get('dovsg_version')}, git {m.get('git')}_\n"
    )
    out = Path(out)
    atomic_write_json(out, doc)
    md_path = out.with_suffix(".md")
    atomic_write_text(md_path, markdown + footer)
    return out, md_path


@contextmanager
def work_folder(work_dir: Path | None, prefix: str) -> Iterator[Path]:
    """The benchmark's working folder: ``work_dir`` (kept, reused between runs) or a
    temporary one removed afterwards."""
    if work_dir is not None:
        path = Path(work_dir)
        path.mkdir(parents=True, exist_ok=True)
        yield path
        return
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        yield Path(tmp)


def single_thread_worker() -> None:
    """Initializer of a benchmark's worker process: one thread each (the workers already share
    the cores; BLAS and torch would otherwise start one thread per core in every worker)."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is optional
        pass
