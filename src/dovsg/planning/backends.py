"""Build a planner by back-end name (``rules``, ``local``, ``openai``) from the config."""

from __future__ import annotations

import os
from collections.abc import Sequence

from dovsg.config import PlannerConfig
from dovsg.planning.base import BACKENDS, Planner
from dovsg.planning.errors import PlannerError, PlannerUnavailable
from dovsg.planning.http_client import ChatCompletionsClient, is_loopback
from dovsg.planning.llm import LLMPlanner
from dovsg.planning.local_server import LocalLlamaServer
from dovsg.planning.plan import Plan
from dovsg.planning.rules import RulesPlanner

LOCAL_MODEL_NAME = "smollm2"  # llama.cpp's server ignores the name; it serves one model


def _llm_planner(client: ChatCompletionsClient, name: str, cfg: PlannerConfig) -> LLMPlanner:
    return LLMPlanner(
        client,
        name=name,
        max_retries=cfg.local_max_retries if name == "local" else cfg.max_retries,
        retry_backoff_s=cfg.retry_backoff_s,
        temperature=cfg.temperature,
        max_tokens=cfg.max_tokens,
        max_subtasks=cfg.max_subtasks,
        json_schema=cfg.json_schema,
        ground_labels=cfg.ground_labels,
        require_grounded=cfg.require_grounded,
    )


def openai_planner(cfg: PlannerConfig) -> LLMPlanner:
    """OpenAI or any compatible server; the key comes from ``cfg.api_key_env``.

    A loopback base URL (vLLM, Ollama, llama.cpp on this machine) needs no key.
    """
    key = os.environ.get(cfg.api_key_env) or None
    if key is None and not is_loopback(cfg.openai_base_url):
        raise PlannerUnavailable(
            f"openai: no API key (set ${cfg.api_key_env}) for {cfg.openai_base_url}"
        )
    client = ChatCompletionsClient(cfg.openai_base_url, cfg.openai_model, key, cfg.timeout_s)
    return _llm_planner(client, "openai", cfg)


class LocalPlanner:
    """xllamacpp serving a GGUF on 127.0.0.1, driven through the same HTTP client as openai.

    The server starts at the first :meth:`plan` (tens of seconds at most) and stops in
    :meth:`close` (or when used as a context manager).
    """

    name = "local"

    def __init__(self, cfg: PlannerConfig) -> None:
        self.cfg = cfg
        self.server = LocalLlamaServer(
            cfg.local_model_path or None,
            context=cfg.local_context,
            threads=cfg.local_threads,
            startup_timeout_s=cfg.local_startup_timeout_s,
        )
        self._planner: LLMPlanner | None = None

    def _ensure(self) -> LLMPlanner:
        if self._planner is None:
            self.server.start()
            client = ChatCompletionsClient(
                self.server.base_url, LOCAL_MODEL_NAME, None, self.cfg.local_timeout_s
            )
            self._planner = _llm_planner(client, "local", self.cfg)
        return self._planner

    def plan(self, instruction: str, labels: Sequence[str] = ()) -> Plan:
        return self._ensure().plan(instruction, labels)

    def close(self) -> None:
        self.server.stop()
        self._planner = None

    def __enter__(self) -> LocalPlanner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_planner(name: str, cfg: PlannerConfig | None = None) -> Planner:
    """The planner called ``name``; raises PlannerUnavailable when it cannot be used here."""
    cfg = cfg or PlannerConfig()
    if name == "rules":
        return RulesPlanner(max_subtasks=cfg.max_subtasks)
    if name == "local":
        return LocalPlanner(cfg)
    if name == "openai":
        return openai_planner(cfg)
    raise PlannerError(f"unknown planner back end {name!r} (known: {', '.join(BACKENDS)})")
