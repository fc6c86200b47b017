"""``dovsg bench planner``: exact-match accuracy (articles ignored) per back end and set.

Sets:

- ``handwritten``: ``planning/data/instructions.jsonl`` (varied verbs, word order, politeness,
  pronouns, sources, "then"/"and"; each with its expected plan);
- ``simulator``: the long-term trials of :mod:`dovsg.sim.trials` (instruction + ground-truth
  plan), read from an existing run folder or generated into a temporary one.

A back end that cannot run here (no key, no server, no model) is reported as ``null`` with the
reason; so is a set that cannot be built. A model back end may be given a time budget: it then
scores the instructions it reached, and the document says how many.
"""

from __future__ import annotations

import json
import logging
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.errors import DatasetError, DovsgError
from dovsg.planning.base import Planner
from dovsg.planning.errors import PlannerError, PlannerUnavailable
from dovsg.planning.plan import (
    PICK_UP,
    PLACE,
    Plan,
    comparable_name,
    plans_match,
    validate_plan,
)

log = logging.getLogger(__name__)

HANDWRITTEN = "handwritten"
SIMULATOR = "simulator"
SIM_ROOMS = ("kitchen", "living_room", "office", "bedroom")


@dataclass(frozen=True)
class Case:
    id: str
    set: str
    instruction: str
    expected: Plan
    tags: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()  # the memory's labels, passed to the planner


def load_cases(lines: Iterable[str], set_name: str, origin: str) -> list[Case]:
    cases = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            doc = json.loads(line)
            expected = validate_plan(doc["plan"])
            cases.append(
                Case(
                    str(doc.get("id", n)),
                    set_name,
                    str(doc["instruction"]),
                    expected,
                    tuple(doc.get("tags", ())),
                )
            )
        except (json.JSONDecodeError, KeyError, TypeError, PlannerError) as exc:
            raise DatasetError(origin, f"line {n}: not an instruction record ({exc})") from None
    return cases


def handwritten_cases(path: str | Path | None = None) -> list[Case]:
    """The instruction set shipped with dovsg (or the JSONL file at ``path``)."""
    if path is not None:
        text = Path(path).read_text(encoding="utf-8")
        origin = str(path)
    else:
        res = resources.files("dovsg.planning").joinpath("data/instructions.jsonl")
        text, origin = res.read_text(encoding="utf-8"), str(res)
    return load_cases(text.splitlines(), HANDWRITTEN, origin)


def trial_cases(folder: str | Path) -> list[Case]:
    """Instruction and ground-truth plan of every ``trials/*/trial.json`` under ``folder``.

    The labels of the trial's scene graph (``change/scene_graph.json``, the world the robot
    maps) stand in for the memory, so model back ends see the names they can ground.
    """
    from dovsg.planning.memory_labels import read_memory_labels

    cases = []
    for path in sorted(Path(folder).rglob("trial.json")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        rel = path.parent.relative_to(folder).parts
        graph = path.parent / "change" / "scene_graph.json"
        labels = tuple(read_memory_labels(graph)) if graph.is_file() else ()
        cases.append(
            Case(
                "/".join(p for p in rel if p != "trials"),
                SIMULATOR,
                doc["instruction"],
                validate_plan(doc["plan"]),
                (doc.get("level", ""),),
                labels,
            )
        )
    return cases


def generate_simulator_cases(
    cfg: Config, out: Path, per_level: int, rooms: Sequence[str] = SIM_ROOMS
) -> list[Case]:
    """Scan small simulated rooms and draw their long-term trials (about 10 s per room)."""
    from dovsg.sim.changes import LEVELS
    from dovsg.sim.scan import scan_room
    from dovsg.sim.trials import generate_trials

    for k, room in enumerate(rooms):
        run = scan_room(room, k, out / room, cfg, frames=4, width=160, height=120)
        for level in LEVELS:
            generate_trials(run, level, per_level, k, cfg)
    return trial_cases(out)


def classify_failure(case: Case, plan: Plan | None) -> str:
    """Why a reply missed: no valid plan, wrong steps, hallucinated or altered names."""
    if plan is None:
        return "no valid plan"
    exp = case.expected.subtasks
    if [s.action for s in plan.subtasks] != [s.action for s in exp]:
        if len(plan) != len(exp):
            return "wrong number of steps"
        return "wrong action order"
    words = set((comparable_name(case.instruction) or "").split()) | {"back"}
    names = {n for s in plan.subtasks for n in (s.object1, s.object2) if n}
    if any(not set((comparable_name(n) or "").split()) <= words for n in names):
        return "names not in the instruction"
    wrong_place = any(
        s.action == PLACE and comparable_name(s.object2) != comparable_name(e.object2)
        for s, e in zip(plan.subtasks, exp, strict=True)
    )
    if wrong_place:
        return "wrong destination"
    wrong_pick = any(
        s.action == PICK_UP and comparable_name(s.object1) != comparable_name(e.object1)
        for s, e in zip(plan.subtasks, exp, strict=True)
    )
    return "wrong object" if wrong_pick else "wrong source (object2 of Go to)"


def evaluate(
    planner: Planner,
    cases: Sequence[Case],
    *,
    budget_s: float | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> list[dict[str, Any]]:
    """One record per case reached within the budget: plan, match, error, seconds."""
    records: list[dict[str, Any]] = []
    start = clock()
    for case in cases:
        if budget_s is not None and records and clock() - start > budget_s:
            break
        t0 = clock()
        plan: Plan | None = None
        error = None
        try:
            plan = planner.plan(case.instruction, case.labels)
        except PlannerUnavailable:
            raise
        except DovsgError as exc:
            error = str(exc)
        match = plan is not None and plans_match(plan, case.expected)
        log.info("%s %s %s: %s", planner.name, case.id, "ok" if match else "miss", case.instruction)
        records.append(
            {
                "id": case.id,
                "set": case.set,
                "match": match,
                "plan": plan.to_dict() if plan else None,
                "error": error,
                "failure": None if match else classify_failure(case, plan),
                "seconds": round(clock() - t0, 3),
            }
        )
    return records


def run_planner_benchmark(
    cfg: Config,
    backends: Sequence[str],
    *,
    instructions: str | Path | None = None,
    sim_run: str | Path | None = None,
    sim_per_level: int = 2,
    model_budget_s: float | None = 600.0,
    make: Callable[[str], Planner] | None = None,
) -> dict[str, Any]:
    """The benchmark's results (the keys of issue 10: ``accuracy``, ``instructions``)."""
    from dovsg.planning.backends import make_planner

    make = make or (lambda name: make_planner(name, cfg.planner))
    sets: dict[str, list[Case]] = {HANDWRITTEN: handwritten_cases(instructions)}
    set_notes = {HANDWRITTEN: str(instructions or "dovsg/planning/data/instructions.jsonl")}
    try:
        if sim_run is not None:
            sets[SIMULATOR] = trial_cases(sim_run)
            set_notes[SIMULATOR] = f"trials read from {sim_run}"
        else:
            with tempfile.TemporaryDirectory(prefix="dovsg-plan-sim-") as tmp:
                sets[SIMULATOR] = generate_simulator_cases(cfg, Path(tmp), sim_per_level)
            set_notes[SIMULATOR] = (
                f"generated: {sim_per_level} trial(s) per level in each of {len(SIM_ROOMS)} "
                "rooms (dovsg.sim.trials)"
            )
        if not sets[SIMULATOR]:
            raise DovsgError("no trial.json found")
    except (ImportError, DovsgError, OSError) as exc:
        sets.pop(SIMULATOR, None)
        set_notes[SIMULATOR] = f"unavailable: {exc}"

    accuracy: dict[str, Any] = {}
    reasons: dict[str, str] = {}
    evaluated: dict[str, dict[str, int]] = {}
    failures: dict[str, dict[str, int]] = {}
    per_case: dict[str, dict[str, Any]] = {}
    timing: dict[str, float] = {}
    for name in backends:
        budget = None if name == "rules" else model_budget_s
        try:
            planner = make(name)
        except PlannerUnavailable as exc:
            accuracy[name], reasons[name] = None, str(exc)
            continue
        records: list[dict[str, Any]] = []
        try:
            for cases in sets.values():
                # the budget is shared across sets; each set gets at least its first case
                remaining = None if budget is None else budget / len(sets)
                records += evaluate(planner, cases, budget_s=remaining)
        except PlannerUnavailable as exc:
            accuracy[name], reasons[name] = None, str(exc)
            continue
        finally:
            planner.close()
        accuracy[name] = {s: None for s in (HANDWRITTEN, SIMULATOR)}
        evaluated[name] = {}
        for s in sets:
            got = [r for r in records if r["set"] == s]
            evaluated[name][s] = len(got)
            if got:
                accuracy[name][s] = round(sum(r["match"] for r in got) / len(got), 4)
        failures[name] = dict(Counter(r["failure"] for r in records if r["failure"]))
        secs = [r["seconds"] for r in records]
        timing[name] = round(sum(secs) / len(secs), 3) if secs else 0.0
        for r in records:
            entry = per_case.setdefault(r["id"], {})
            entry[name] = {k: r[k] for k in ("match", "plan", "error", "failure", "seconds")}

    instructions_out = []
    for cases in sets.values():
        for c in cases:
            instructions_out.append(
                {
                    "id": c.id,
                    "set": c.set,
                    "instruction": c.instruction,
                    "tags": list(c.tags),
                    "expected": c.expected.to_dict(),
                    "results": per_case.get(c.id, {}),
                }
            )
    return {
        "accuracy": accuracy,
        "unavailable": reasons,
        "sets": {
            s: {"count": len(sets[s]) if s in sets else None, "note": set_notes.get(s, "")}
            for s in (HANDWRITTEN, SIMULATOR)
        },
        "evaluated": evaluated,
        "failures": failures,
        "mean_seconds_per_instruction": timing,
        "model_budget_s": model_budget_s,
        "instructions": instructions_out,
    }


def markdown_report(doc: dict[str, Any]) -> str:
    from dovsg.eval.benchio import markdown_table

    rows = []
    for name, acc in doc["accuracy"].items():
        if acc is None:
            rows.append([name, None, None, None, doc["unavailable"].get(name, "")])
            continue
        ev = doc["evaluated"].get(name, {})
        fails = ", ".join(f"{k}: {v}" for k, v in sorted(doc["failures"].get(name, {}).items()))
        rows.append(
            [
                name,
                acc.get(HANDWRITTEN),
                acc.get(SIMULATOR),
                " / ".join(f"{s} {n}" for s, n in ev.items()),
                fails or "-",
            ]
        )
    table = markdown_table(
        ["back end", "handwritten", "simulator", "evaluated", "failures / reason"], rows
    )
    notes = "".join(f"- {s}: {v['count']} ({v['note']})\n" for s, v in doc["sets"].items())
    return "# Planner benchmark (exact match, articles ignored)\n\n" + table + "\nSets:\n" + notes
