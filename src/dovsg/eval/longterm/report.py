"""The benchmark document (``levels``, ``efficiency``, ``trials`` + facts) and its Markdown."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dovsg.eval.benchio import markdown_table
from dovsg.eval.longterm.scoring import RATES, SKILLS, aggregate

# Paper Table II (DovSG vs OK-Robot, successes / attempts) and Table I (DovSG)
PAPER = {
    "minor": {
        "dovsg": {"scda": 0.9537, "sga": 0.8875, "pick": 111 / 137, "place": 80 / 93,
                  "nav": 228 / 236, "longterm": 33 / 80},
        "static": {"pick": 84 / 110, "place": 53 / 64, "nav": 179 / 210, "longterm": 12 / 80},
    },
    "appearance": {
        "dovsg": {"scda": 0.9322, "sga": 0.8486, "pick": 111 / 136, "place": 83 / 95,
                  "nav": 239 / 254, "longterm": 28 / 80},
        "static": {"pick": 61 / 92, "place": 40 / 51, "nav": 146 / 184, "longterm": 0.0},
    },
    "positional": {
        "dovsg": {"scda": 0.9423, "sga": 0.8372, "pick": 108 / 133, "place": 74 / 85,
                  "nav": 224 / 245, "longterm": 23 / 80},
        "static": {"pick": 59 / 87, "place": 42 / 51, "nav": 137 / 180, "longterm": 0.0},
    },
}  # fmt: skip


def targets(
    levels_out: dict[str, Any], overall: dict[str, Any], eff: dict[str, Any]
) -> dict[str, Any]:
    """The issue's targets: dovsg long-term >= 2x static per level and > 35 % overall; dovsg
    update time >= 20x below rebuild, in wall seconds and in CPU seconds (which the load of
    the other workers does not inflate)."""
    out: dict[str, Any] = {}
    for lv, per in levels_out.items():
        d = per.get("dovsg", {}).get("longterm")
        s = per.get("static", {}).get("longterm")
        out[f"longterm_2x_static_{lv}"] = (
            None if d is None or s is None else bool(d >= 2 * s and d > 0)
        )
    d_all = overall.get("dovsg", {}).get("longterm")
    out["longterm_overall_above_35pct"] = None if d_all is None else bool(d_all > 0.35)
    du = eff.get("dovsg", {}).get("update_s")
    ru = eff.get("rebuild", {}).get("update_s")
    out["update_speedup_vs_rebuild"] = None if not du or ru is None else ru / du
    out["update_20x_below_rebuild"] = None if not du or ru is None else bool(ru >= 20 * du)
    dc = eff.get("dovsg", {}).get("update_cpu_s")
    rc = eff.get("rebuild", {}).get("update_cpu_s")
    out["update_speedup_vs_rebuild_cpu"] = None if not dc or rc is None else rc / dc
    out["update_20x_below_rebuild_cpu"] = None if not dc or rc is None else bool(rc >= 20 * dc)
    return out


def results_document(
    run: dict[str, Any],
    levels: Sequence[str],
    methods: Sequence[str],
    options: dict[str, Any],
) -> dict[str, Any]:
    logs = run["logs"]
    agg = aggregate(logs, levels, methods)
    return {
        "levels": agg["levels"],
        "overall": agg["overall"],
        "efficiency": agg["efficiency"],
        "trials": {
            "per_level": {lv: len({g["trial"] for g in logs if g["level"] == lv}) for lv in levels},
            "episodes": run["episodes"],
            "ids": sorted({g["trial"] for g in logs}),
        },
        "targets": targets(agg["levels"], agg["overall"], agg["efficiency"]),
        "paper": {lv: PAPER[lv] for lv in levels if lv in PAPER},
        "options": options,
        "rooms_info": run["rooms_info"],
        "failed_rooms": run["failed_rooms"],
        "wall_s": run["wall_s"],
        "episodes_detail": [
            _brief(g) for g in sorted(logs, key=lambda g: (g["trial"], g["method"]))
        ],
    }


def _brief(g: dict[str, Any]) -> dict[str, Any]:
    first_fail = None
    for t in g.get("tasks", []):
        for s in t["steps"]:
            if not s["ok"]:
                reason = s["attempts"][-1]["reason"] if s["attempts"] else ""
                first_fail = first_fail or f"task {t['task']} {s['action']}: {reason[:160]}"
    sc = g.get("scores_after_task1") or {}
    return {
        "trial": g["trial"],
        "method": g["method"],
        "longterm": g["longterm"],
        "tasks_ok": [t.get("ok") for t in g.get("tasks", [])],
        "skills": g["skills"],
        "sga": sc.get("sga"),
        "scda": sc.get("scda"),
        "first_failure": first_fail,
        "error": g.get("error"),
        "wall_s": g.get("wall_s"),
    }


def _fmt_rate(entry: dict[str, Any], k: str) -> str:
    v = entry.get(k)
    if v is None:
        return "n/a"
    c = entry.get("counts", {}).get(k)
    return f"{100 * v:.1f} % ({c[0]}/{c[1]})" if c else f"{100 * v:.1f} %"


def markdown(doc: dict[str, Any], methods: Sequence[str]) -> str:
    lines = ["# dovsg bench longterm", ""]
    headers = ["level", "method", *RATES, "trials"]
    rows = []
    for lv, per in doc["levels"].items():
        for m in methods:
            e = per.get(m, {})
            rows.append([lv, m, *(_fmt_rate(e, k) for k in RATES), e.get("trials")])
    for m in methods:
        e = doc["overall"].get(m, {})
        rows.append(["all", m, *(_fmt_rate(e, k) for k in RATES), e.get("trials")])
    lines.append(markdown_table(headers, rows))
    eff_rows = [
        [
            m,
            doc["efficiency"][m]["memory_bytes"],
            doc["efficiency"][m]["update_s"],
            doc["efficiency"][m]["update_s_per_trial"],
            doc["efficiency"][m].get("update_cpu_s"),
            doc["efficiency"][m].get("with_index_and_store_cpu_s"),
            doc["efficiency"][m]["updates"],
        ]
        for m in methods
    ]
    lines.append("## Efficiency (paper Table III)\n")
    lines.append(
        markdown_table(
            [
                "method",
                "memory_bytes",
                "update_s (mean per update)",
                "update s per trial",
                "update CPU s (mean per update)",
                "CPU s with reloc index and store write",
                "updates",
            ],
            eff_rows,
        )
    )
    lines.append("## Targets\n")
    lines.append(markdown_table(["target", "value"], list(doc["targets"].items())))
    lines.append("## Paper (Tables I-II)\n")
    prow = []
    for lv, per in doc["paper"].items():
        for m, vals in per.items():
            prow.append([lv, m, *(vals.get(k) for k in RATES)])
    lines.append(markdown_table(["level", "method", *RATES], prow))
    ep = doc["trials"]["episodes"]
    lines.append(
        f"episodes: planned {ep['planned']}, ran {ep['ran']}, reused {ep['reused']}, "
        f"not started (budget) {ep['not_started']}, errors {ep['errors']}; wall {doc['wall_s']} s; "
        f"command: `{doc.get('command', '')}`\n"
    )
    lines.append("## Episodes\n")
    lines.append(
        markdown_table(
            ["trial", "method", "long-term", "tasks", *SKILLS, "sga", "first failure"],
            [
                [
                    e["trial"],
                    e["method"],
                    e["longterm"],
                    e["tasks_ok"],
                    *(f"{e['skills'][k][0]}/{e['skills'][k][1]}" for k in SKILLS),
                    e["sga"],
                    (e["error"] or e["first_failure"] or "").replace("|", "/")[:140],
                ]
                for e in doc["episodes_detail"]
            ],
        )
    )
    return "\n".join(lines)


__all__ = ["PAPER", "markdown", "results_document", "targets"]
