from __future__ import annotations

import json

import pytest

from dovsg.cli import main
from dovsg.config import Config
from dovsg.planning.bench import (
    Case,
    classify_failure,
    handwritten_cases,
    markdown_report,
    run_planner_benchmark,
    trial_cases,
)
from dovsg.planning.errors import PlannerError, PlannerUnavailable
from dovsg.planning.plan import validate_plan
from dovsg.planning.rules import decompose

MOVE2 = {
    "subtasks": [
        {"action": "Go to", "object1": "mug", "object2": None},
        {"action": "Pick up", "object1": "mug", "object2": None},
        {"action": "Go to", "object1": "table", "object2": None},
        {"action": "Place", "object1": "mug", "object2": "table"},
        {"action": "Go to", "object1": "lemon", "object2": None},
        {"action": "Pick up", "object1": "lemon", "object2": None},
        {"action": "Go to", "object1": "shelf", "object2": None},
        {"action": "Place", "object1": "lemon", "object2": "shelf"},
    ]
}


@pytest.fixture
def sim_run(tmp_path):
    trial = tmp_path / "run" / "trials" / "minor-0"
    trial.mkdir(parents=True)
    doc = {
        "instruction": "Please move the mug to the table, then move the lemon to the shelf.",
        "plan": MOVE2,
        "level": "minor",
    }
    (trial / "trial.json").write_text(json.dumps(doc))
    (trial / "change").mkdir()
    graph = {"nodes": [{"id": "floor", "label": "floor"}, {"id": "b1", "label": "mug"},
                       {"id": "b2", "label": "table"}], "edges": []}  # fmt: skip
    (trial / "change" / "scene_graph.json").write_text(json.dumps(graph))
    return tmp_path / "run"


@pytest.fixture
def small_set(tmp_path):
    p = tmp_path / "set.jsonl"
    rows = [
        {
            "id": "a",
            "instruction": "Go to the sofa.",
            "plan": decompose("go to the sofa").to_dict(),
        },
        {
            "id": "b",
            "instruction": "Bring me the cup.",
            "plan": decompose("bring me the cup").to_dict(),
        },
    ]
    p.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return p


def test_shipped_set_loads():
    cases = handwritten_cases()
    assert len(cases) >= 60
    assert all(c.set == "handwritten" and len(c.expected) >= 1 for c in cases)


def test_trial_cases(sim_run):
    (case,) = trial_cases(sim_run)
    assert case.set == "simulator" and case.tags == ("minor",)
    assert case.labels == ("mug", "table")
    assert len(case.expected) == 8


def test_benchmark_scores_and_reports_unavailable(monkeypatch, sim_run, small_set):
    monkeypatch.delenv("DOVSG_NO_KEY", raising=False)
    cfg = Config()
    cfg.planner.api_key_env = "DOVSG_NO_KEY"
    doc = run_planner_benchmark(cfg, ["rules", "openai"], instructions=small_set, sim_run=sim_run)
    assert doc["accuracy"]["rules"] == {"handwritten": 1.0, "simulator": 1.0}
    assert doc["accuracy"]["openai"] is None
    assert "DOVSG_NO_KEY" in doc["unavailable"]["openai"]
    assert doc["evaluated"]["rules"] == {"handwritten": 2, "simulator": 1}
    assert {i["id"] for i in doc["instructions"]} == {"a", "b", "minor-0"}
    assert doc["instructions"][0]["results"]["rules"]["match"] is True
    md = markdown_report(doc)
    assert "| rules | 1 | 1 |" in md and "openai" in md


class _Flaky:
    """A model back end that fails the cup and goes away at ``gone_on``."""

    name = "local"

    def __init__(self, gone_on="lemon"):
        self.gone_on = gone_on
        self.labels_seen = []

    def plan(self, instruction, labels=()):
        self.labels_seen.append(tuple(labels))
        if self.gone_on in instruction:
            raise PlannerUnavailable("server went away")
        if "cup" in instruction:
            raise PlannerError("no valid plan after 4 attempts")
        return decompose(instruction)

    def close(self):
        pass


def test_benchmark_failures_and_unreachable_mid_run(sim_run, small_set):
    doc = run_planner_benchmark(
        Config(), ["local"], instructions=small_set, sim_run=sim_run, make=lambda n: _Flaky()
    )
    assert doc["accuracy"]["local"] is None
    assert doc["unavailable"]["local"] == "server went away"
    doc = run_planner_benchmark(
        Config(), ["local"], instructions=small_set, make=lambda n: _Flaky(),
        sim_run=small_set.parent / "no-trials",
    )  # fmt: skip
    assert doc["accuracy"]["local"] == {"handwritten": 0.5, "simulator": None}
    assert doc["failures"]["local"] == {"no valid plan": 1}
    assert doc["sets"]["simulator"]["count"] is None
    assert "no trial.json" in doc["sets"]["simulator"]["note"]


def test_budget_limits_model_back_ends(small_set, sim_run):
    doc = run_planner_benchmark(
        Config(), ["local"], instructions=small_set, sim_run=sim_run,
        model_budget_s=0.0, make=lambda n: _Flaky(gone_on="nothing"),
    )  # fmt: skip
    # a zero budget still scores each set's first case
    assert doc["evaluated"]["local"] == {"handwritten": 1, "simulator": 1}


def test_simulator_cases_pass_their_labels(small_set, sim_run):
    flaky = _Flaky(gone_on="nothing")
    run_planner_benchmark(
        Config(), ["local"], instructions=small_set, sim_run=sim_run, make=lambda n: flaky
    )
    assert flaky.labels_seen == [(), (), ("mug", "table")]


def test_classify_failure():
    case = Case("x", "handwritten", "Bring me the cup from the table.",
                decompose("Bring me the cup from the table."))  # fmt: skip
    assert classify_failure(case, None) == "no valid plan"
    shorter = validate_plan({"subtasks": [{"action": "Go to", "object1": "cup"}]})
    assert classify_failure(case, shorter) == "wrong number of steps"
    invented = decompose("Bring me the mug from the table.")
    assert classify_failure(case, invented) == "names not in the instruction"
    no_source = decompose("Bring me the cup.")
    assert classify_failure(case, no_source) == "wrong source (object2 of Go to)"


def test_cli_plan_json(capsys, tmp_path):
    labels = tmp_path / "labels.json"
    labels.write_text('["mug", "sink"]')
    rc = main(["plan", "Could you put the mug in the sink?", "--json", "--memory", str(labels)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert [s["action"] for s in doc["subtasks"]] == ["Go to", "Pick up", "Go to", "Place"]
    assert doc["subtasks"][3] == {"action": "Place", "object1": "mug", "object2": "sink"}


def test_cli_plan_errors(capsys, tmp_path):
    assert main(["plan", "The weather is nice.", "--json"]) == 2
    assert "no action verb" in capsys.readouterr().err
    assert main(["plan", "go home", "--backend", "gpt"]) == 2
    assert main(["plan", "go home", "--memory", str(tmp_path / "none.json")]) == 2


def test_cli_bench_planner(capsys, tmp_path, sim_run, small_set, monkeypatch):
    monkeypatch.delenv("DOVSG_NO_KEY", raising=False)
    out = tmp_path / "planner.json"
    rc = main(["--set", "planner.api_key_env=DOVSG_NO_KEY", "bench", "planner", "--json",
               str(out), "--backends", "rules,openai", "--instructions", str(small_set),
               "--sim-run", str(sim_run)])  # fmt: skip
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["accuracy"]["rules"]["handwritten"] == 1.0
    doc = json.loads(out.read_text())
    assert {"accuracy", "instructions", "machine", "config"} <= set(doc)
    assert doc["accuracy"]["openai"] is None
    assert out.with_suffix(".md").read_text().startswith("# Planner benchmark")
