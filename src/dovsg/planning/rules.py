"""The ``rules`` back end: a deterministic, offline instruction decomposer.

Pipeline (each step a small pure function):

1-3. :mod:`dovsg.planning.sentences` - tokens, politeness and hedges removed ("could you
   please", "for me", "thanks"), clauses split at connectors ("and", "then", "after that",
   commas) and put in the order ordering words say ("first ... then", "A, but first B",
   "before A, B", "A after B");
4. :func:`parse_clause` - a verb frame from the lexicon (PICK, FETCH, PUT, MOVE, GO), the object
   phrase, location phrases (source and target), particles ("back", "up"), "me"; a clause
   without a verb inherits the previous one's ("bring me the charger and then the headphones");
5. :func:`resolve` - pronouns ("it", "them", or no object at all) and merging "take X ... and put
   it on Y" into one move;
6. :func:`emit_subtasks` - the paper's conventions: move X to Y is Go to(X, src|null),
   Pick up(X), Go to(Y, null), Place(X, Y); bring/give me X is Go to(X, src|null), Pick up(X),
   Go to(back, null); go to X is one Go to.

Names are copied from the instruction without leading determiners ("the", "my", ...), as the
paper does ("red pepper", "top of the shelf").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from dovsg.planning import lexicon as lx
from dovsg.planning.errors import InstructionParseError
from dovsg.planning.plan import BACK, GO_TO, PICK_UP, PLACE, Plan, Subtask, validate_plan
from dovsg.planning.sentences import match_phrase as _match
from dovsg.planning.sentences import split_clauses, strip_fillers, tokenize

PICK, FETCH, PUT, MOVE, GO = "pick", "fetch", "put", "move", "go"
THERE = "there"  # "put it there": the place the robot went to last
_PLACE_PRONOUNS = frozenset({"it", "that", "this", "there", "them"})

_CONTRACTIONS = {"you're": ("you", "are"), "that's": ("that", "is"), "it's": ("it", "is")}
_PREP_KIND = (
    {p: "directional" for p in lx.DIRECTIONAL_PREPS}
    | {p: "static" for p in lx.STATIC_PREPS}
    | {p: "source" for p in lx.SOURCE_PREPS}
)


# ---- 4: clause frames -------------------------------------------------------------------
@dataclass
class Clause:
    frame: str
    verb: str
    name: str | None = None  # explicit object (or GO target)
    pronoun: str | None = None  # "it" | "them" | "implicit"
    source: str | None = None
    dest: str | None = None
    dest_default: bool = False  # FETCH's "back" that no word asked for
    back_particle: bool = False
    elided: bool = False
    group: int = 0
    text: str = ""


@dataclass
class _Args:
    head: list[str] = field(default_factory=list)
    pps: list[tuple[str, list[str]]] = field(default_factory=list)  # (kind, tokens)
    particles: set[str] = field(default_factory=set)
    person: bool = False  # "me" / "to me" / "here"
    benefactive: bool = False  # "for me": a pick becomes a fetch
    there: bool = False


def _name(tokens: Sequence[str]) -> str | None:
    words = list(tokens)
    while words and words[0] in lx.DETERMINERS:
        words = words[1:]
    while words and words[-1] in lx.RELATIVE_WORDS | lx.PARTICLES:
        words = words[:-1]
    return " ".join(words) or None


def _parse_args(tokens: Sequence[str]) -> _Args:
    """Split what follows the verb into the object phrase and location phrases."""
    args = _Args()
    current = args.head
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        nxt = tokens[i + 1] if i + 1 < len(tokens) else None
        if tok in {"here"}:
            args.person = True
            i += 1
            continue
        if tok == "for" and nxt in {"me", "us"}:  # "grab a banana for me"
            args.benefactive = True
            i += 2
            continue
        if tok == "there":
            args.there = True
            i += 1
            continue
        if tok in lx.PARTICLES and (not current or current[-1] not in lx.DETERMINERS):
            at_start = current is args.head and not current
            ends = nxt is None or nxt in lx.PARTICLES or nxt in {"here", "there"}
            if at_start or ends or _match(tokens, i + 1, lx.ALL_PREPS):
                args.particles.add(tok)
                i += 1
                continue
        if current and tok in lx.RELATIVE_WORDS:
            j = i
            while j < len(tokens) and tokens[j] in lx.RELATIVE_WORDS:
                j += 1
            if j == len(tokens) or _match(tokens, j, lx.ALL_PREPS):
                i = j
                continue
        n = _match(tokens, i, lx.ALL_PREPS)
        if n:
            kind = _PREP_KIND[tuple(tokens[i : i + n])]
            args.pps.append((kind, []))
            current = args.pps[-1][1]
            i += n
            continue
        current.append(tok)
        i += 1
    return args


def _object(tokens: Sequence[str]) -> tuple[str | None, str | None]:
    """(name, pronoun) of an object phrase."""
    if not tokens:
        return None, "implicit"
    if _match(tokens, 0, lx.PLURAL_PRONOUNS) == len(tokens):
        return None, "them"
    if _match(tokens, 0, lx.SINGULAR_PRONOUNS) == len(tokens):
        return None, "it"
    name = _name(tokens)
    return (name, None) if name else (None, "implicit")


def _locations(args: _Args, frame: str, held: bool) -> tuple[str | None, str | None]:
    """(source, target) of a clause from its location phrases.

    ``held``: the object is a pronoun or omitted, so it is in the gripper and a static phrase
    describes the target ("put it on the counter next to the kettle"), not a source.
    """
    dest: str | None = None
    src: str | None = None
    named: list[tuple[str, str | None, bool]] = []
    for kind, toks in args.pps:
        person = bool(toks) and all(t in lx.PERSON_WORDS for t in toks)
        name = _name(toks)
        if name is not None or person:  # "from under the bed": the empty "from" goes
            named.append((kind, name, person))
    directional = [n for n in named if n[0] == "directional"]
    static = [n for n in named if n[0] == "static"]
    sources = [n for n in named if n[0] == "source"]
    target = None
    if directional:
        target = directional[-1]
    elif frame == PUT and static:
        target = static[0] if held else static[-1]
    if target is not None:
        dest = BACK if target[2] else target[1]
        if dest in _PLACE_PRONOUNS:
            dest = THERE  # "go to the table and put the cup on it"
    if args.person and dest is None:
        dest = BACK
    rest = [n for n in sources + static if n is not target and not n[2]]
    if rest and not (held and not sources):
        src = THERE if rest[0][1] in _PLACE_PRONOUNS else rest[0][1]
    return src, dest


def _verb(tokens: list[str]) -> tuple[str | None, str, list[str]]:
    """(base verb, frame, remaining tokens); frame "" when no verb starts the clause."""
    n = _match(tokens, 0, lx.FETCH_PHRASES)
    if n:
        return "bring", FETCH, tokens[n:]
    if not tokens or tokens[0] not in lx.VERB_FORMS:
        return None, "", tokens
    verb, rest = lx.VERB_FORMS[tokens[0]], tokens[1:]
    if verb == "pick" and rest[:1] == ["up"]:
        rest = rest[1:]
    if verb in lx.GO_VERBS:
        return verb, GO, rest
    if verb in {"move", "get", "return"} and rest[:1] and rest[0] in {"to", "back", "over"}:
        return verb, GO, rest  # "move to the table", "get back", "return to the kitchen"
    if verb in {"return", "come"} and all(t in lx.PERSON_WORDS | {"back", "to"} for t in rest):
        return verb, GO, ["back"]  # "return", "return here", "come back to me"
    if verb in lx.PICK_VERBS:
        return verb, PICK, rest
    if verb in lx.FETCH_VERBS:
        return verb, FETCH, rest
    if verb in lx.PUT_VERBS:
        return verb, PUT, rest
    return verb, MOVE, rest


def _strip_markers(tokens: list[str]) -> list[str]:
    while tokens:
        n = _match(tokens, 0, lx.FIRST_MARKERS)
        if not n or (n == len(tokens) and tokens[0] not in {"first", "then"}):
            break
        tokens = tokens[n:]
    return tokens


def _go_clause(verb: str, rest: list[str], text: str) -> Clause | None:
    back = False
    while rest and rest[0] in lx.GO_PREPOSITIONS | {"back", "around", "on"}:
        back = back or rest[0] == "back"
        rest = rest[1:]
    if rest and rest[0] in lx.VERB_FORMS and lx.VERB_FORMS[rest[0]] not in lx.GO_VERBS:
        return None  # "go get the cup": the second verb carries the meaning
    args = _parse_args(rest)
    name, pronoun = _object(args.head)
    person = bool(args.head) and all(t in lx.PERSON_WORDS for t in args.head)
    if person or args.person or (name is None and pronoun == "implicit" and back):
        return Clause(GO, verb, name=BACK, text=text)
    if name is None and pronoun == "implicit":
        if verb in {"go", "come", "head", "walk"} and not args.pps:
            return None  # "go and get the cup"
        raise InstructionParseError(f"where to go in {text!r}?")
    src = next((_name(t) for _, t in args.pps if _name(t)), None)
    return Clause(GO, verb, name=name, pronoun=pronoun, source=src, text=text)


def _frame_clause(frame: str, verb: str, rest: list[str], text: str) -> Clause:
    indirect = False
    if frame in {FETCH, PICK, MOVE} and rest[:1] and rest[0] in {"me", "us"}:
        indirect, rest = True, rest[1:]
    args = _parse_args(rest)
    name, pronoun = _object(args.head)
    src, dest = _locations(args, PUT if frame == PUT else MOVE, held=name is None)
    back_particle = "back" in args.particles
    if args.there and dest is None:
        dest = THERE
    clause = Clause(frame, verb, name=name, pronoun=pronoun, source=src, text=text)
    if dest == BACK or indirect:
        clause.frame, clause.dest = FETCH, BACK
    elif dest is not None:
        clause.frame, clause.dest = PUT, dest
    elif frame == FETCH or ((back_particle or args.benefactive) and frame in {PICK, MOVE}):
        explicit = back_particle or args.benefactive
        clause.frame, clause.dest, clause.dest_default = FETCH, BACK, not explicit
    elif frame == PUT:
        clause.back_particle = back_particle
    else:
        clause.frame = PICK
    return clause


def parse_clause(tokens: list[str], previous: Clause | None) -> Clause | None:
    """One clause; ``None`` for a verb that only introduces the next one ("go and ...")."""
    tokens = _strip_markers(tokens)
    text = " ".join(tokens)
    if not tokens:
        return None
    if tokens in (["back"], ["come", "back"], ["go", "back"]):
        return Clause(GO, "go", name=BACK, text=text)
    if (
        previous is not None
        and len(tokens) > 2
        and tokens[0] in {"it", "they", "those", "these", "that"}
        and tokens[1] in {"is", "are", "was", "were", "should", "might", "may", "must"}
    ):
        # "Would you fetch my glasses? They are on the nightstand.": where the object is
        args = _parse_args([t for t in tokens[2:] if t != "be"])
        place = next((_name(t) for _, t in args.pps if _name(t)), None)
        if place is None:
            raise InstructionParseError(f"cannot read {text!r}")
        previous.source = previous.source or place
        return None
    verb, frame, rest = _verb(tokens)
    if verb is not None:
        if frame == GO:
            if rest and lx.VERB_FORMS.get(rest[0], "go") not in lx.GO_VERBS:
                return parse_clause(rest, previous)  # "go get the cup"
            return _go_clause(verb, rest, text)
        return _frame_clause(frame, verb, rest, text)
    if previous is None:
        raise InstructionParseError(f"no action verb in {text!r}")
    # An elided verb: the clause repeats the previous one's frame with a new object.
    if previous.frame == GO:
        elided = _go_clause(previous.verb, list(tokens), text)
    else:
        base = {PUT: PUT, FETCH: FETCH}.get(previous.frame, PICK)
        elided = _frame_clause(base, previous.verb, list(tokens), text)
    if elided is None:
        raise InstructionParseError(f"cannot read {text!r}")
    if elided.frame != GO and elided.name is None and elided.pronoun == "implicit":
        # "move the lamp off the desk and onto the floor": more about the same clause
        previous.source = previous.source or elided.source
        if elided.dest is not None and (previous.dest is None or previous.dest_default):
            previous.frame, previous.dest = elided.frame, elided.dest
            previous.dest_default = False
        return None
    if elided.frame != GO and elided.dest is None and previous.dest is not None:
        elided.frame, elided.dest = previous.frame, previous.dest
        elided.dest_default = previous.dest_default
    elided.elided, elided.group = True, previous.group
    return elided


def parse_clauses(instruction: str) -> list[Clause]:
    tokens = strip_fillers(tokenize(instruction))
    for i, tok in enumerate(tokens):
        if tok in _CONTRACTIONS:
            tokens[i : i + 1] = _CONTRACTIONS[tok]
    clauses: list[Clause] = []
    for group, seg in enumerate(split_clauses(tokens)):
        clause = parse_clause(seg, clauses[-1] if clauses else None)
        if clause is None:
            continue
        if not clause.elided:
            clause.group = group
        clauses.append(clause)
    # "put the cup and the plate in the sink": the first clause borrows its target (and its
    # source: "bring me the apple and the orange from the bowl")
    for a, b in zip(reversed(clauses[:-1]), reversed(clauses[1:]), strict=True):
        if b.elided and b.group == a.group and a.source is None and a.name is not None:
            a.source = b.source
        borrow = a.dest is None or (a.dest_default and b.dest not in (None, BACK))
        if b.elided and b.group == a.group and borrow and b.dest is not None:
            a.frame, a.dest, a.dest_default = b.frame, b.dest, b.dest_default
    if not clauses:
        raise InstructionParseError(f"no action in {instruction!r}")
    return clauses


# ---- 5: pronouns and merging ------------------------------------------------------------
@dataclass
class Action:
    """A resolved step: one object, where it is, where it goes."""

    frame: str
    name: str
    source: str | None = None
    dest: str | None = None
    back_particle: bool = False
    dest_near: str | None = None  # where the target is ("the sink" in "the kitchen")
    verb: str = ""


def _absorbable(action: Action) -> bool:
    return action.frame in {PICK, PUT} or (action.frame == FETCH and action.dest == "default")


def resolve(clauses: Sequence[Clause]) -> list[Action]:
    actions: list[Action] = []
    last_group: list[str] = []
    last_group_id = -1
    held: str | None = None
    for k, c in enumerate(clauses):
        if c.name is not None:
            names = [c.name]
            if c.elided and c.group == last_group_id:
                last_group = [*last_group, c.name]
            else:
                last_group, last_group_id = [c.name], c.group
        elif c.pronoun == "them":
            names = list(last_group)
        elif c.pronoun == "it" or (c.pronoun == "implicit" and held is None):
            names = last_group[-1:]
        else:
            names = [held] if held else []
        if not names and c.pronoun in {"it", "them"}:
            # "put the laptop on the desk after you pick it up": the name comes later
            later = next((d.name for d in clauses[k + 1 :] if d.name and d.frame != GO), None)
            names = [later] if later else []
        if not names:
            raise InstructionParseError(f"what does {c.text!r} refer to?")
        sources: dict[str, str | None] = {n: c.source for n in names}
        near: dict[str, str | None] = dict.fromkeys(names)
        if c.name is None and c.frame != GO:
            # "take X from Y and put it on Z": the pick merges into the move;
            # "take X to Y and put it in Z": Y is where Z is
            while actions and _absorbable(actions[-1]) and actions[-1].name in sources:
                last = actions[-1]
                if last.frame == PUT and (c.frame != PUT or last.verb not in lx.CARRY_VERBS):
                    break
                taken = actions.pop()
                sources[taken.name] = taken.source or sources[taken.name]
                if taken.frame == PUT and taken.dest not in (None, THERE, BACK):
                    near[taken.name] = taken.dest
        dest = "default" if c.dest_default else c.dest
        for n in names:
            actions.append(Action(c.frame, n, sources[n], dest, c.back_particle, near[n], c.verb))
            if c.frame in {PICK, FETCH}:
                held = n
            elif c.frame == PUT:
                held = None
    return actions


# ---- 6: subtasks ------------------------------------------------------------------------
@dataclass
class _State:
    held: str | None = None
    at: str | None = None
    origins: dict[str, str | None] = field(default_factory=dict)
    out: list[Subtask] = field(default_factory=list)

    def go(self, target: str, near: str | None = None) -> None:
        if self.at != target:
            self.out.append(Subtask(GO_TO, target, near))
            self.at = target
        if target == BACK:
            self.held = None  # handed over to the person

    def pick(self, name: str, source: str | None) -> None:
        if self.held == name:
            return
        if source == THERE:
            source = self.at if self.at not in (None, BACK, name) else None
        self.origins.setdefault(name, source)
        self.go(name, source)
        self.out.append(Subtask(PICK_UP, name, None))
        self.held = name


def emit_subtasks(actions: Sequence[Action]) -> list[Subtask]:
    st = _State()
    for a in actions:
        if a.frame == GO:
            if a.name == BACK:
                st.go(BACK)
            else:
                st.at = None  # an explicit "go to" is always emitted
                st.go(a.name, a.source)
            continue
        if a.frame == PICK:
            st.pick(a.name, a.source)
            continue
        if a.frame == FETCH:
            st.pick(a.name, a.source)
            st.go(BACK)
            continue
        dest = a.dest
        if dest is None and a.back_particle:
            dest = st.origins.get(a.name)
        if dest in (None, THERE):
            dest = st.at if st.at not in (None, BACK, a.name) else None
        if dest is None:
            raise InstructionParseError(f"where should {a.name!r} go?")
        st.pick(a.name, a.source)
        st.go(dest, a.dest_near if a.dest_near != dest else None)
        st.out.append(Subtask(PLACE, a.name, dest))
        st.held = None
    return st.out


def _check_fetch_defaults(actions: list[Action]) -> list[Action]:
    return [replace(a, dest=BACK) if a.dest == "default" else a for a in actions]


class RulesPlanner:
    """Deterministic decomposer; ``labels`` are accepted for the interface and not needed."""

    name = "rules"

    def __init__(self, max_subtasks: int = 16) -> None:
        self.max_subtasks = max_subtasks

    def plan(self, instruction: str, labels: Sequence[str] = ()) -> Plan:
        return decompose(instruction, max_subtasks=self.max_subtasks)

    def close(self) -> None:
        return None


def decompose(instruction: str, *, max_subtasks: int = 16) -> Plan:
    """The validated plan of one instruction (raises InstructionParseError when unreadable)."""
    actions = _check_fetch_defaults(resolve(parse_clauses(instruction)))
    subtasks = emit_subtasks(actions)
    return validate_plan({"subtasks": [s.to_dict() for s in subtasks]}, max_subtasks=max_subtasks)
