"""Every failed step of an episode log carries a reason, the judge's when the executor had none."""

from __future__ import annotations

from types import SimpleNamespace

from dovsg.eval.criteria import Verdict
from dovsg.eval.longterm.episode import _judge_task


def _sub(action: str, ok: bool, reason: str = "") -> dict:
    return {
        "action": action,
        "object1": "can",
        "object2": None,
        "ok": ok,
        "attempts": [{"ok": ok, "reason": reason, "target_id": "o1", "detail": {}}],
    }


def test_a_step_the_judge_fails_gets_the_judges_reason() -> None:
    judge = SimpleNamespace(verdicts={0: Verdict(False, "stopped 0.66 m from the target", {})})
    ep = {"subtasks": [_sub("Go to", True), _sub("Pick up", True)], "seconds": {}}
    out = _judge_task(ep, judge, None, None, {}, ["a", "a", "b", "a"], 1)  # type: ignore[arg-type]
    assert len(out["steps"]) == 1  # judging stops at the first failure
    step = out["steps"][0]
    assert step["executor_ok"] and not step["ok"]
    assert step["attempts"][-1]["reason"] == "judge: stopped 0.66 m from the target"
    assert step["verdict"]["reason"] == "stopped 0.66 m from the target"


def test_unjudged_and_reasonless_failures_say_so() -> None:
    judge = SimpleNamespace(verdicts={})
    ep = {"subtasks": [_sub("Go to", True)], "seconds": {}}
    step = _judge_task(ep, judge, None, None, {}, ["a"] * 4, 1)["steps"][0]  # type: ignore[arg-type]
    assert not step["ok"] and "not judged" in step["attempts"][-1]["reason"]
    ep = {"subtasks": [_sub("Go to", False)], "seconds": {}}
    step = _judge_task(ep, judge, None, None, {}, ["a"] * 4, 1)["steps"][0]  # type: ignore[arg-type]
    assert not step["ok"] and step["attempts"][-1]["reason"]
    ok = SimpleNamespace(verdicts={0: Verdict(True, "", {})})
    ep = {"subtasks": [_sub("Go to", True)], "seconds": {}}
    step = _judge_task(ep, ok, None, None, {}, ["a"] * 4, 1)["steps"][0]  # type: ignore[arg-type]
    assert step["ok"] and step["attempts"][-1]["reason"] == ""
