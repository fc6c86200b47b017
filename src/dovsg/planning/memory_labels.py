"""Object labels known to the memory, for grounding planner prompts (``--memory``).

What is read, in order:

- a JSON file holding a list of strings: those labels;
- a JSON file holding a scene graph (``{"schema": "dovsg.scene_graph", "nodes": [...]}``,
  formats.md): the ``label`` of every node except ``floor``;
- a JSON object with a ``labels`` list of strings;
- a folder (a memory store): its ``scene_graph.json`` (the newest ``versions/*/scene_graph.json``
  when the store keeps versions), read as above.

Labels are lower-cased, de-duplicated and returned sorted.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dovsg.errors import DatasetError

GRAPH_FILE = "scene_graph.json"


def labels_from_document(doc: Any, origin: str | Path) -> list[str]:
    """Labels of a decoded JSON document (a list, a scene graph or ``{"labels": [...]}``)."""
    if isinstance(doc, list):
        raw = doc
    elif isinstance(doc, dict) and isinstance(doc.get("nodes"), list):
        raw = [n.get("label") for n in doc["nodes"] if isinstance(n, dict)]
        raw = [r for r in raw if r != "floor"]
    elif isinstance(doc, dict) and isinstance(doc.get("labels"), list):
        raw = doc["labels"]
    else:
        raise DatasetError(origin, "expected a list of labels, a scene graph or {'labels': [...]}")
    bad = [r for r in raw if not isinstance(r, str) or not r.strip()]
    if bad:
        raise DatasetError(origin, f"labels must be non-empty strings, got {bad[0]!r}")
    return sorted({r.strip().lower() for r in raw})


def _graph_file(folder: Path) -> Path:
    direct = folder / GRAPH_FILE
    if direct.is_file():
        return direct
    versions = sorted(
        (p for p in folder.glob(f"versions/*/{GRAPH_FILE}")),
        key=lambda p: (len(p.parent.name), p.parent.name),
    )
    if versions:
        return versions[-1]
    raise DatasetError(folder, f"no {GRAPH_FILE} (nor versions/*/{GRAPH_FILE}) in this memory")


def read_memory_labels(path: str | Path) -> list[str]:
    """The object labels stored at ``path`` (a JSON file or a memory folder)."""
    path = Path(path)
    if path.is_dir():
        path = _graph_file(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DatasetError(path, f"cannot read memory labels ({exc.strerror})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DatasetError(path, f"not valid JSON ({exc.msg}, line {exc.lineno})") from None
    return labels_from_document(doc, path)
