"""The change report of ``dovsg update`` (formats.md) as JSON and as readable text."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dovsg.change.detect import FOUND, Change
from dovsg.graph.scene_graph import SceneGraph

SCHEMA = "dovsg.change_report"


def _round(v: list[float] | None) -> list[float] | None:
    return None if v is None else [round(float(x), 4) for x in v]


def change_report(
    version_from: int,
    version_to: int | None,
    changes: Sequence[Change],
    relocalisation: dict[str, Any],
    new_graph: SceneGraph,
    old_graph: SceneGraph | None = None,
) -> dict[str, Any]:
    """The JSON document; ``version_to`` is None for a refused update (nothing written)."""
    rows, found = [], []
    for c in changes:
        if c.kind == FOUND:  # first mapped now, not a scene change
            found.append(
                {
                    "object": c.object,
                    "label": c.label,
                    "new_centroid": _round(c.new_centroid),
                    "new_parent": new_graph.parent(c.object),
                    "evidence": dict(c.evidence),
                }
            )
            continue
        old_parent = old_graph.parent(c.object) if old_graph is not None else None
        new_parent = new_graph.parent(c.object) if c.kind != "removed" else None
        rows.append(
            {
                "object": c.object,
                "label": c.label,
                "kind": c.kind,
                "old_centroid": _round(c.old_centroid),
                "new_centroid": _round(c.new_centroid),
                "old_parent": old_parent if c.kind != "appeared" else None,
                "new_parent": new_parent,
                "evidence": dict(c.evidence),
            }
        )
    return {
        "schema": SCHEMA,
        "version_from": version_from,
        "version_to": version_to,
        "applied": version_to is not None,
        "changes": rows,
        "found": found,
        "relocalisation": relocalisation,
    }


def report_digest(report: dict[str, Any]) -> dict[str, Any]:
    """The short form of a change report an episode log keeps: each change's object, label and
    kind, and how many objects were found (new to the map but not a change)."""
    return {
        "changes": [
            {"object": c["object"], "label": c["label"], "kind": c["kind"]}
            for c in report.get("changes", [])
        ],
        "found": len(report.get("found", [])),
    }


def _xyz(v: Any) -> str:
    return "-" if v is None else "(" + ", ".join(f"{x:.2f}" for x in v) + ")"


def report_text(report: dict[str, Any]) -> str:
    """A few readable lines: one per change, then the relocalisation."""
    lines = []
    if report.get("applied"):
        lines.append(
            f"memory version {report['version_from']} -> {report['version_to']}: "
            f"{len(report['changes'])} change(s)"
        )
    else:
        lines.append(f"update refused: memory stays at version {report['version_from']}")
    for c in report["changes"]:
        ev = ", ".join(f"{k} {v}" for k, v in c["evidence"].items())
        if c["kind"] == "moved":
            what = (
                f"moved {_xyz(c['old_centroid'])} -> {_xyz(c['new_centroid'])}, "
                f"parent {c['old_parent']} -> {c['new_parent']}"
            )
        elif c["kind"] == "appeared":
            what = f"appeared at {_xyz(c['new_centroid'])} on {c['new_parent']}"
        else:
            what = f"removed from {_xyz(c['old_centroid'])} (was on {c['old_parent']})"
        lines.append(f"  {c['object']} {c['label']}: {what} [{ev}]")
    if report.get("found"):
        names = ", ".join(f"{f['object']} {f['label']}" for f in report["found"])
        lines.append(f"  first mapped (not changes): {names}")
    r = report.get("relocalisation", {})
    fit, rmse = r.get("fitness"), r.get("rmse")
    lines.append(
        f"relocalisation {'ok' if r.get('ok') else 'FAILED'}"
        + (f", fitness {fit:.3f}, rmse {rmse * 1000:.1f} mm" if fit is not None and rmse else "")
    )
    for o in r.get("observations", []):
        if not o.get("ok") and "failure" in o:
            lines.append(
                f"  {o['observation']}: {o['failure']['reason']}: {o['failure']['message']}"
            )
    return "\n".join(lines)


__all__ = ["SCHEMA", "change_report", "report_text"]
