"""The run report of a long-term job (``runs/<run-id>/report.json`` and ``report.md``).

The JSON document (schema ``dovsg.run_report``, version 1):

- ``status``: ``ok`` (every stage ran and both tasks succeeded), ``partial`` (a stage could not
  run or a task failed; ``failures`` says which and why) or ``failed`` (a real error);
- ``instruction`` and ``tasks``: per task its instruction, ``ok`` (null when it was not
  executed) and its subtasks, each with ``action``, ``object1``, ``object2``, ``ok``,
  ``attempts`` and the last attempt's ``reason``;
- ``changes``: ``applied`` (the simulator's ground truth, formats.md change entries),
  ``detected`` (the change reports of the memory versions written during the run) and
  ``score`` (detected / missed / false, as in ``dovsg bench changes``);
- ``memory``: the store's path and one row per version (objects, edges, message, changes);
- ``execution``, ``mapping``, ``quality``, ``pictures``, ``recording``, ``timings_s``,
  ``failures``, ``machine``.

Everything here is pure (dicts in, text out) except :func:`write_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dovsg.fsutil import atomic_write_json, atomic_write_text

SCHEMA = "dovsg.run_report"
VERSION = 1
STATUSES = ("ok", "partial", "failed")


def task_outcomes(
    tasks: Sequence[dict[str, Any]],
    plan: Sequence[dict[str, Any]],
    episode: dict[str, Any] | None,
    verdicts: Sequence[bool | None] = (),
) -> list[dict[str, Any]]:
    """Split a plan (and the executor's episode log, when there is one) into the tasks.

    The plan has ``len(plan) // len(tasks)`` subtasks per task, in order; the episode's
    subtasks follow the plan until the executor stopped. ``verdicts`` (optional, one per task)
    are the success criteria's answers; without them a task is ok when all its subtasks are.
    """
    if not tasks:
        return []
    per = max(1, len(plan) // len(tasks))
    logged = list((episode or {}).get("subtasks", []))
    out = []
    for t, task in enumerate(tasks):
        rows = []
        for k in range(t * per, min((t + 1) * per, len(plan))):
            step = plan[k]
            log = logged[k] if k < len(logged) else None
            attempts = (log or {}).get("attempts", [])
            rows.append(
                {
                    "action": step["action"],
                    "object1": step.get("object1"),
                    "object2": step.get("object2"),
                    "ok": None if log is None else bool(log.get("ok")),
                    "attempts": len(attempts),
                    "reason": attempts[-1].get("reason", "") if attempts else "",
                    # every failed try's reason: the first often says why the last was left
                    "reasons": [a.get("reason", "") for a in attempts if not a.get("ok")],
                }
            )
        ran = [r["ok"] for r in rows if r["ok"] is not None]
        ok: bool | None = None
        if t < len(verdicts) and verdicts[t] is not None:
            ok = bool(verdicts[t])
        elif episode is not None:
            ok = bool(ran) and len(ran) == len(rows) and all(ran)
        out.append(
            {
                "task": t + 1,
                "instruction": task.get("instruction", ""),
                "object": task.get("object"),
                "destination": task.get("destination"),
                "ok": ok,
                "subtasks": rows,
            }
        )
    return out


def detected_changes(version_reports: Sequence[dict[str, Any] | None]) -> list[dict[str, Any]]:
    """The scene changes the memory updates reported, in order, with the version that did."""
    out = []
    for rep in version_reports:
        if not rep:
            continue
        for c in rep.get("changes", []):
            out.append(
                {
                    "version": rep.get("version_to"),
                    "object": c["object"],
                    "label": c.get("label"),
                    "kind": c["kind"],
                    "old_parent": c.get("old_parent"),
                    "new_parent": c.get("new_parent"),
                    "old_xyz": _xyz(c.get("old_centroid")),
                    "new_xyz": _xyz(c.get("new_centroid")),
                }
            )
    return out


def _xyz(point: Sequence[float] | None) -> list[float] | None:
    return None if point is None else [round(float(v), 3) for v in point[:3]]


def overall_status(tasks: Sequence[dict[str, Any]], failures: Sequence[dict[str, Any]]) -> str:
    if any(f.get("fatal") for f in failures):
        return "failed"
    if failures or not tasks or any(t["ok"] is not True for t in tasks):
        return "partial"
    return "ok"


def report_markdown(doc: dict[str, Any]) -> str:
    """The report as Markdown (pictures linked by their names in the run folder)."""
    pics = doc.get("pictures", {})
    lines = [
        f"# dovsg run {doc['run_id']}",
        "",
        f"**Status: {doc['status']}.** {doc.get('summary', '')}",
        "",
        f"Instruction: *{doc.get('instruction', '')}*",
        "",
    ]
    sc = doc.get("scenario")
    if sc:
        lacks = [k.replace("_", " ") for k, v in sc.get("merit", {}).items() if not v]
        if sc.get("executable"):
            start = sc.get("start") or []
            where = f", the robot starting at ({start[0]:.2f}, {start[1]:.2f})" if start else ""
            head = (
                f"Trial `{sc.get('trial')}` (the executable draw's trial {sc.get('draw')} of "
                f"the seed, found in {sc.get('attempts')} draw attempts{where}"
            )
        else:
            head = f"Trial `{sc.get('trial')}` (draw {sc.get('draw')} of {sc.get('draws')}"
            if sc.get("not_executable"):
                head += f"; no executable trial: {sc['not_executable']}"
        lines += [
            head + (f"; falls short of: {', '.join(lacks)}" if lacks else "") + ").",
            "",
        ]
    if "top_view" in pics:
        lines += [f"![top view]({pics['top_view']})", ""]
    if doc.get("failures"):
        lines += ["## What failed", ""]
        lines += [f"- **{f['stage']}**: {f['message']}" for f in doc["failures"]]
        lines.append("")
    lines += ["## Tasks", ""]
    ex = doc.get("execution", {})
    if ex:
        lines += [f"Execution: {ex.get('mode', '?')}. {ex.get('note', '')}".rstrip(), ""]
    lines += ["| task | subtask | ok | attempts | reason |", "|---|---|---|---|---|"]
    for t in doc.get("tasks", []):
        lines.append(f"| **{t['task']}: {t['instruction']}** | | {_mark(t['ok'])} | | |")
        for s in t["subtasks"]:
            what = s["action"] + " " + str(s["object1"])
            if s.get("object2"):
                what += f" -> {s['object2']}"
            tries = [r for r in s.get("reasons") or [s.get("reason", "")] if r]
            if len(set(tries)) <= 1:  # one reason (or the same on every try): once
                text = tries[0] if tries else ""
            else:
                text = "; ".join(f"{k}: {r}" for k, r in enumerate(tries, 1))
            reason = text.replace("|", "/")[:240]
            lines.append(f"| | {what} | {_mark(s['ok'])} | {s['attempts']} | {reason} |")
    ch = doc.get("changes", {})
    lines += ["", "## Scene changes: applied vs detected", ""]
    lines += ["Positions are object centres (x, y, z) in metres, in the world frame.", ""]
    lines += ["| applied (simulator) | kind | level | from | to |", "|---|---|---|---|---|"]
    for a in ch.get("applied", []):
        lines.append(
            f"| {a.get('label')} ({a.get('object')}) | {a.get('kind')} | {a.get('level')} "
            f"| {_place(a, 'old')} | {_place(a, 'new')} |"
        )
    lines += ["", "| detected (memory) | kind | version | from | to |", "|---|---|---|---|---|"]
    for d in ch.get("detected", []):
        kind = str(d.get("kind")) + (" (by the robot)" if d.get("by_robot") else "")
        lines.append(
            f"| {d.get('label')} ({d.get('object')}) | {kind} | {d.get('version')} "
            f"| {_place(d, 'old')} | {_place(d, 'new')} |"
        )
    score = ch.get("score")
    if score:
        lines += [
            "",
            f"Detected {len(score['detected'])} of {len(score['truth'])} applied changes; "
            f"missed: {_pairs(score['missed'])}; false: "
            + (", ".join(f"{f.get('label')} {f.get('kind')}" for f in score["false"]) or "none")
            + ".",
        ]
        if any(d.get("by_robot") for d in ch.get("detected", [])):
            lines.append(
                "Changes the robot made itself (the objects it picked up and placed) are "
                "listed, not scored."
            )
    if "changes" in pics:
        lines += ["", f"![changes]({pics['changes']})"]
    mem = doc.get("memory", {})
    lines += ["", "## Memory versions", "", f"Store: `{mem.get('path', '')}`", ""]
    lines += ["| version | objects | edges | changes | message |", "|---|---|---|---|---|"]
    for v in mem.get("versions", []):
        lines.append(
            f"| {v['version']} | {v.get('objects')} | {v.get('edges')} | {v.get('changes', 0)} "
            f"| {v.get('message', '')} |"
        )
    lines += ["", "## Scene graph before and after", ""]
    for key, name in (("graph_before", "before"), ("graph_after", "after")):
        if key in pics:
            lines.append(f"![graph {name}]({pics[key]})")
    q, m = doc.get("quality"), doc.get("mapping")
    if m:
        lines += [
            "",
            "## Map",
            "",
            f"{m.get('frames')} frames, {m.get('detections')} detections -> "
            f"{m.get('objects')} objects.",
        ]
    if q:
        lines.append(
            f"Against the simulator's ground truth: precision {q['precision']:.2f}, "
            f"recall {q['recall']:.2f}, label accuracy {q['label_accuracy']:.2f}."
        )
    rec = doc.get("recording")
    lines += ["", "## Viewer", ""]
    lines.append(
        f"Rerun recording: `{rec}` (open with `rerun {rec}`)."
        if rec
        else "No rerun recording (see What failed)."
    )
    lines += ["", "## Timings", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in doc.get("timings_s", {}).items()]
    total = sum(doc.get("timings_s", {}).values())
    mach = doc.get("machine", {})
    lines += [
        f"| total | {total:.1f} |",
        "",
        f"_machine: {mach.get('cores')} cores, load {_load(mach.get('load_avg'))}, "
        f"git {mach.get('git')}_",
        "",
    ]
    return "\n".join(lines)


def write_report(folder: str | Path, doc: dict[str, Any]) -> tuple[Path, Path]:
    """``report.json`` and ``report.md`` in ``folder`` (atomic writes)."""
    check_report(doc)
    folder = Path(folder)
    return (
        atomic_write_json(folder / "report.json", doc),
        atomic_write_text(folder / "report.md", report_markdown(doc)),
    )


def check_report(doc: dict[str, Any]) -> None:
    """Raise ValueError when the document breaks the schema's promises."""
    missing = [k for k in ("run_id", "status", "tasks", "changes", "memory") if k not in doc]
    if missing:
        raise ValueError(f"run report lacks {', '.join(missing)}")
    if doc["status"] not in STATUSES:
        raise ValueError(f"run report status {doc['status']!r} not in {STATUSES}")
    if doc["status"] != "ok" and not doc.get("failures") and all(t.get("ok") for t in doc["tasks"]):
        raise ValueError("a run report that is not ok must say what failed")


def _place(row: dict[str, Any], side: str) -> str:
    """'table (o47) at (0.26, 0.25, 0.86)': the parent (its label when known) and the
    position of one side (old / new) of a change row; '-' when neither is known."""
    parent, label = row.get(f"{side}_parent"), row.get(f"{side}_parent_label")
    xyz = row.get(f"{side}_xyz")
    where = [] if parent is None else [f"{label} ({parent})" if label else str(parent)]
    if xyz is not None:
        where.append("at (" + ", ".join(f"{v:.2f}" for v in xyz) + ")")
    return " ".join(where) or "-"


def _mark(ok: bool | None) -> str:
    return "-" if ok is None else ("yes" if ok else "**no**")


def _pairs(pairs: Sequence[Sequence[str]]) -> str:
    return ", ".join(f"{a} {b}" for a, b in pairs) or "none"


def _load(load: Any) -> str:
    return "?" if not load else "/".join(f"{x:.1f}" for x in load)


__all__ = [
    "SCHEMA",
    "VERSION",
    "check_report",
    "detected_changes",
    "overall_status",
    "report_markdown",
    "task_outcomes",
    "write_report",
]
