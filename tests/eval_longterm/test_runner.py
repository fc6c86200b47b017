"""Resume and budget logic of the runner, on logs written by hand (no simulation)."""

from __future__ import annotations

import json
from pathlib import Path

from dovsg.config import Config
from dovsg.eval.longterm.runner import failed_log, read_log, run_longterm, trial_digest
from dovsg.eval.longterm.trialset import Paths, TrialKey
from dovsg.sim.trial_cache import DRAW_VERSION


def _trial(paths: Paths, key: TrialKey, version: int = DRAW_VERSION) -> Path:
    """A trial file as the draw writes it (only what the resume logic reads)."""
    out = paths.trial(key) / "trial.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"schema": "dovsg.sim_trial", "draw_version": version}))
    return out


def _write(paths: Paths, key: TrialKey, method: str, longterm: bool) -> None:
    trial = paths.trial(key) / "trial.json"
    if not trial.is_file():
        _trial(paths, key)
    log = failed_log(key, method) | {
        "longterm": longterm,
        "skills": {"nav": [1, 1], "pick": [1, 1], "place": [1, 1]},
        "trial_sha256": trial_digest(trial),
    }
    out = paths.log(key, method)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(log))


def test_finished_logs_are_reused_not_rerun(tmp_path: Path) -> None:
    paths = Paths(tmp_path)
    key = TrialKey(0, "kitchen", 0, "minor")
    for m, ok in (("dovsg", True), ("static", False), ("rebuild", True)):
        _write(paths, key, m, ok)
    run = run_longterm(Config(), ["kitchen"], ["minor"], 1, tmp_path, workers=1)
    assert run["episodes"]["reused"] == 3 and run["episodes"]["ran"] == 0
    assert sorted((g["method"], g["longterm"]) for g in run["logs"]) == [
        ("dovsg", True),
        ("rebuild", True),
        ("static", False),
    ]
    assert not paths.memory("kitchen-s0").exists()  # nothing was prepared: nothing to run
    assert not (paths.run("kitchen-s0") / "scan.json").exists()


def test_logs_of_another_draw_of_the_trial_are_rerun(tmp_path: Path) -> None:
    paths = Paths(tmp_path)
    redrawn, stale = TrialKey(0, "kitchen", 0, "minor"), TrialKey(1, "kitchen", 0, "minor")
    for key in (redrawn, stale):
        for m in ("dovsg", "static", "rebuild"):
            _write(paths, key, m, True)
    # the same version drew trial 0 again (another map): its logs no longer match it
    (paths.trial(redrawn) / "trial.json").write_text(
        json.dumps({"schema": "dovsg.sim_trial", "draw_version": DRAW_VERSION, "seed": 1})
    )
    _trial(paths, stale, version=DRAW_VERSION - 1)  # drawn by older checks
    run = run_longterm(Config(), ["kitchen"], ["minor"], 2, tmp_path, workers=1, budget_minutes=0)
    ep = run["episodes"]
    assert ep["planned"] == 6 and ep["reused"] == 0 and ep["not_started"] == 6
    assert not paths.trial(stale).exists()  # deleted, to be drawn again
    assert (paths.trial(redrawn) / "trial.json").is_file()


def test_budget_spent_starts_nothing(tmp_path: Path) -> None:
    paths = Paths(tmp_path)
    _write(paths, TrialKey(0, "kitchen", 0, "minor"), "dovsg", True)
    run = run_longterm(Config(), ["kitchen"], ["minor"], 2, tmp_path, workers=1, budget_minutes=0.0)
    ep = run["episodes"]
    assert ep["planned"] == 6 and ep["reused"] == 1 and ep["ran"] == 0
    assert ep["not_started"] == 5
    assert not paths.memory("kitchen-s0").exists()


def test_unreadable_or_foreign_logs_are_rerun(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text("{not json")
    assert read_log(p) is None
    p.write_text(json.dumps({"schema": "something else"}))
    assert read_log(p) is None
    assert read_log(tmp_path / "missing.json") is None
