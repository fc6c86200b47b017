"""Instruction text to ordered clauses: the first steps of the ``rules`` planner.

:func:`tokenize` (lower case, words, sentence punctuation), :func:`strip_fillers` (politeness
and hedges: "could you please", "for me"), :func:`split_clauses` (connectors such as "and",
"then", "after that" and commas, and ordering words: "first ... then", "A, but first B",
"before A, B", "A after B"). The phrase lists are in :mod:`dovsg.planning.lexicon`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from dovsg.planning import lexicon as lx

_TOKEN = re.compile(r"[a-z0-9]+(?:['-][a-z0-9]+)*|[,.;!?]")


def tokenize(text: str) -> list[str]:
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'")
    return _TOKEN.findall(text)


def match_phrase(tokens: Sequence[str], i: int, phrases: Sequence[tuple[str, ...]]) -> int:
    """Length of the longest phrase that starts at ``tokens[i]`` (0 when none)."""
    best = 0
    for p in phrases:
        n = len(p)
        if n > best and tuple(tokens[i : i + n]) == p:
            best = n
    return best


def strip_fillers(tokens: Sequence[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(tokens):
        if tuple(tokens[i : i + 3]) == ("as", "well", "as"):  # a connector, not a filler
            out += tokens[i : i + 3]
            i += 3
            continue
        n = match_phrase(tokens, i, lx.FILLERS)
        if n:
            i += n
            continue
        if not out and tokens[i] == "robot":  # "robot, bring me ..."
            i += 1
            continue
        out.append(tokens[i])
        i += 1
    return out


@dataclass
class _Segment:
    role: str  # seq | prepend | lead_before | mid_after
    tokens: list[str] = field(default_factory=list)


def _is_connector_here(tokens: Sequence[str], i: int, n: int) -> bool:
    word = tokens[i]
    nxt = tokens[i + n] if i + n < len(tokens) else None
    prev = tokens[i - 1] if i > 0 else None
    if word == "next" and n == 1 and nxt == "to":  # "next to" is a preposition
        return False
    # "the second drawer" and "the next shelf" are ordinals, not connectors
    return not (n == 1 and word in {"second", "next", "then"} and prev in lx.DETERMINERS)


def _unwrap_relatives(tokens: Sequence[str]) -> list[str]:
    """Drop the commas around "the cup, which is on the table, ..." so it stays one clause."""
    out = list(tokens)
    i = 0
    while i < len(out) - 1:
        if out[i] == "," and out[i + 1] in {"which", "who", "that"}:
            del out[i]
            j = i
            while j < len(out) and out[j] not in {",", ".", ";", "!", "?", "and", "then"}:
                j += 1
            if j < len(out) and out[j] == ",":
                del out[j]
        i += 1
    return out


def split_clauses(tokens: Sequence[str]) -> list[list[str]]:
    """Clauses in the order they are to be done."""
    tokens = _unwrap_relatives(tokens)
    segments: list[_Segment] = [_Segment("seq")]
    i = 0
    while i < len(tokens):
        cur = segments[-1]
        n = match_phrase(tokens, i, lx.PREPEND_CONNECTORS)
        if n:
            segments.append(_Segment("prepend"))
            i += n
            continue
        n = match_phrase(tokens, i, lx.SEQUENCE_CONNECTORS)
        if n and _is_connector_here(tokens, i, n):
            if cur.tokens or cur.role != "seq":
                segments.append(_Segment("seq"))
            i += n
            continue
        n = match_phrase(tokens, i, lx.BEFORE_WORDS)
        if n:
            segments.append(_Segment("lead_before" if not cur.tokens else "seq"))
            i += n
            continue
        n = match_phrase(tokens, i, lx.AFTER_WORDS)
        if n:
            if cur.tokens:
                segments.append(_Segment("mid_after"))
            else:
                cur.role = "seq"  # "after A, B": already in order
            i += n
            continue
        cur.tokens.append(tokens[i])
        i += 1
    ordered: list[list[str]] = []
    deferred: list[str] | None = None
    for seg in segments:
        if not seg.tokens:
            continue
        if seg.role == "lead_before":
            deferred = seg.tokens
            continue
        if seg.role in {"prepend", "mid_after"} and ordered:
            ordered.insert(len(ordered) - 1, seg.tokens)
        else:
            ordered.append(seg.tokens)
        if deferred is not None:
            ordered.append(deferred)
            deferred = None
    if deferred is not None:
        ordered.append(deferred)
    return ordered


__all__ = ["match_phrase", "split_clauses", "strip_fillers", "tokenize"]
