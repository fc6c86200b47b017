"""A minimal OpenAI-compatible chat-completions client (standard library only).

Works with OpenAI and with local servers that speak the same protocol (vLLM, Ollama,
llama.cpp's server, xllamacpp). One request per call; retries live in the planner, which
knows which failures are worth retrying.
"""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlparse

from dovsg.planning.errors import PlannerError, PlannerUnavailable


class ChatHTTPError(PlannerError):
    """The server answered with an HTTP error status."""

    def __init__(self, status: int, body: str, url: str) -> None:
        self.status = status
        self.body = body
        super().__init__(f"{url}: HTTP {status}: {body[:200]}")


class ChatTimeout(PlannerError):
    """No (complete) answer within the timeout."""


class ChatConnectionError(PlannerUnavailable):
    """The server cannot be reached (refused, unknown host, no route)."""


class ChatProtocolError(PlannerError):
    """A 200 answer that is not a chat completion."""


def is_loopback(base_url: str) -> bool:
    host = urlparse(base_url).hostname or ""
    return host in {"localhost", "127.0.0.1", "::1"} or host.startswith("127.")


@dataclass
class ChatCompletionsClient:
    base_url: str  # e.g. "https://api.openai.com/v1" or "http://127.0.0.1:8080/v1"
    model: str
    api_key: str | None = None
    timeout_s: float = 30.0

    @property
    def url(self) -> str:
        return self.base_url.rstrip("/") + "/chat/completions"

    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        response_format: dict[str, Any] | None = None,
        temperature: float = 0.0,
        max_tokens: int = 512,
    ) -> str:
        """The assistant's text for ``messages`` (raises ChatHTTPError/ChatTimeout/...)."""
        body: dict[str, Any] = {
            "model": self.model,
            "messages": messages,
            "temperature": temperature,
            "max_tokens": max_tokens,
        }
        if response_format is not None:
            body["response_format"] = response_format
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        request = urllib.request.Request(
            self.url, data=json.dumps(body).encode("utf-8"), headers=headers, method="POST"
        )
        try:
            # The timeout bounds the connect and every read, so a server that hangs fails.
            with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
                raw = response.read()
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode("utf-8", "replace") if exc.fp else str(exc.reason)
            raise ChatHTTPError(exc.code, detail, self.url) from None
        except TimeoutError:
            raise ChatTimeout(f"{self.url}: no answer within {self.timeout_s:g} s") from None
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError):
                raise ChatTimeout(f"{self.url}: no answer within {self.timeout_s:g} s") from None
            raise ChatConnectionError(f"{self.url}: cannot connect ({exc.reason})") from None
        except (ConnectionError, OSError) as exc:
            raise ChatConnectionError(f"{self.url}: connection failed ({exc})") from None
        return _content(raw, self.url)


def _content(raw: bytes, url: str) -> str:
    try:
        doc = json.loads(raw.decode("utf-8"))
        message = doc["choices"][0]["message"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, IndexError, TypeError):
        raise ChatProtocolError(f"{url}: not a chat completion: {raw[:200]!r}") from None
    content = message.get("content") if isinstance(message, dict) else None
    if not isinstance(content, str):
        refusal = message.get("refusal") if isinstance(message, dict) else None
        raise ChatProtocolError(f"{url}: no text in the reply (refusal: {refusal!r})")
    return content
