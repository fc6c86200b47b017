"""The chat client and LLM planner against a scripted fake server on 127.0.0.1."""

from __future__ import annotations

import time

import pytest

from dovsg.config import PlannerConfig
from dovsg.planning.backends import make_planner, openai_planner
from dovsg.planning.errors import PlannerError, PlannerUnavailable
from dovsg.planning.http_client import ChatCompletionsClient, ChatConnectionError, is_loopback
from dovsg.planning.llm import LLMPlanner
from tests.planning.conftest import HANG, completion, plan_reply

GOOD = plan_reply(("Go to", "cup", "table"), ("Pick up", "cup", None), ("Go to", "back", None))


def planner(server, *, timeout_s=5.0, retries=2, **kw) -> LLMPlanner:
    client = ChatCompletionsClient(server.base_url, "test-model", "sk-test", timeout_s)
    return LLMPlanner(client, max_retries=retries, sleep=lambda s: None, **kw)


def test_good_reply_and_request_contents(fake_server):
    fake_server.script = [GOOD]
    plan = planner(fake_server).plan("bring me the cup on the table", ["cup", "table"])
    assert next((s.action, s.object1, s.object2) for s in plan.subtasks) == (
        "Go to",
        "cup",
        "table",
    )
    req = fake_server.requests[0]
    assert req["path"] == "/v1/chat/completions"
    assert req["auth"] == "Bearer sk-test"
    body = req["body"]
    assert body["model"] == "test-model" and body["temperature"] == 0.0
    assert body["response_format"]["type"] == "json_schema"
    assert body["messages"][0]["role"] == "system"
    assert "Objects in the robot's memory: cup, table" in body["messages"][-1]["content"]
    # few-shot pairs between the system prompt and the instruction
    assert [m["role"] for m in body["messages"][1:3]] == ["user", "assistant"]


@pytest.mark.parametrize(
    "bad",
    [
        completion("I think you should go to the kitchen."),  # invalid JSON
        plan_reply(("Search", "cup", None)),  # unknown action
        plan_reply(("Go to", "", None)),  # missing object
        completion('{"subtasks": [{"action": "Place", "object1": "cup"}]}'),  # missing object2
        (200, "not json at all"),  # not a chat completion
    ],
)
def test_bad_reply_is_retried_with_the_reason(fake_server, bad):
    fake_server.script = [bad, GOOD]
    plan = planner(fake_server).plan("bring me the cup on the table")
    assert len(plan) == 3
    assert len(fake_server.requests) == 2
    if bad[1].startswith('{"choices'):
        retry_prompt = fake_server.requests[1]["body"]["messages"][-1]["content"]
        assert "previous answer was rejected" in retry_prompt


def test_every_reply_bad_gives_a_clear_error(fake_server):
    fake_server.script = [plan_reply(("Inspect", "cup", None))] * 3
    with pytest.raises(PlannerError, match=r"after 3 attempts: attempt 1: .*unknown action"):
        planner(fake_server).plan("bring me the cup")
    assert len(fake_server.requests) == 3


def test_http_500_is_retried_with_backoff(fake_server):
    pauses: list[float] = []
    fake_server.script = [(500, "boom"), (503, "busy"), GOOD]
    p = planner(fake_server, retries=3)
    p.sleep = pauses.append
    assert len(p.plan("bring me the cup")) == 3
    assert pauses == [0.5, 1.0]


def test_http_500_forever_fails_after_bounded_attempts(fake_server):
    fake_server.script = [(500, "boom")] * 5
    with pytest.raises(PlannerError, match="HTTP 500"):
        planner(fake_server, retries=1).plan("bring me the cup")
    assert len(fake_server.requests) == 2


def test_hanging_server_times_out(fake_server):
    fake_server.script = [HANG, GOOD]
    t0 = time.monotonic()
    plan = planner(fake_server, timeout_s=0.5).plan("bring me the cup")
    assert len(plan) == 3
    assert time.monotonic() - t0 < 5.0


def test_hanging_server_every_time_raises(fake_server):
    fake_server.script = [HANG, HANG]
    with pytest.raises(PlannerError, match=r"no answer within 0\.3 s"):
        planner(fake_server, timeout_s=0.3, retries=1).plan("bring me the cup")


def test_json_schema_refused_falls_back(fake_server):
    fake_server.script = [(400, "response_format not supported"), (422, "no"), GOOD]
    p = planner(fake_server, retries=0)
    assert len(p.plan("bring me the cup")) == 3
    formats = [r["body"].get("response_format") for r in fake_server.requests]
    assert formats[0]["type"] == "json_schema"
    assert formats[1] == {"type": "json_object"}
    assert formats[2] is None
    fake_server.script = [GOOD]
    p.plan("bring me the cup")  # the accepted format is remembered
    assert fake_server.requests[-1]["body"].get("response_format") is None


def test_auth_error_means_unavailable(fake_server):
    fake_server.script = [(401, "bad key")]
    with pytest.raises(PlannerUnavailable, match="401"):
        planner(fake_server).plan("bring me the cup")
    assert len(fake_server.requests) == 1


def test_refused_connection_is_unavailable():
    with pytest.raises(ChatConnectionError):
        ChatCompletionsClient("http://127.0.0.1:9/v1", "m", None, 1.0).complete([])


def test_openai_backend_needs_a_key_unless_loopback(monkeypatch, fake_server):
    monkeypatch.delenv("DOVSG_TEST_KEY", raising=False)
    cfg = PlannerConfig(api_key_env="DOVSG_TEST_KEY", openai_base_url="https://api.example/v1")
    with pytest.raises(PlannerUnavailable, match=r"\$DOVSG_TEST_KEY"):
        openai_planner(cfg)
    cfg = PlannerConfig(api_key_env="DOVSG_TEST_KEY", openai_base_url=fake_server.base_url)
    fake_server.script = [GOOD]
    p = make_planner("openai", cfg)
    assert len(p.plan("bring me the cup")) == 3
    assert fake_server.requests[0]["auth"] is None
    monkeypatch.setenv("DOVSG_TEST_KEY", "sk-env")
    fake_server.script = [GOOD]
    make_planner("openai", cfg).plan("bring me the cup")
    assert fake_server.requests[-1]["auth"] == "Bearer sk-env"


def test_loopback_detection_and_unknown_backend():
    assert is_loopback("http://127.0.0.1:8080/v1") and is_loopback("http://localhost/v1")
    assert not is_loopback("https://api.openai.com/v1")
    with pytest.raises(PlannerError, match="unknown planner back end 'gpt'"):
        make_planner("gpt")
