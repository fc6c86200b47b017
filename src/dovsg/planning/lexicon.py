"""Word lists of the rule-based decomposer: verbs by frame, prepositions, fillers, connectors.

Kept apart from the parser so that extending the vocabulary never touches the grammar.
Every entry is lower case; multi-word entries are tuples of tokens.
"""

from __future__ import annotations

# ---- verbs, by the frame they open ---------------------------------------------------------
# Each base form lists its inflections (gerund, past, participle) so "would you mind moving",
# "after you have moved" and "once you've brought" read like the imperative.
_FORMS: dict[str, tuple[str, ...]] = {
    "bring": ("brings", "bringing", "brought"),
    "fetch": ("fetches", "fetching", "fetched"),
    "get": ("gets", "getting", "got", "gotten"),
    "retrieve": ("retrieves", "retrieving", "retrieved"),
    "give": ("gives", "giving", "gave", "given"),
    "hand": ("hands", "handing", "handed"),
    "pass": ("passes", "passing", "passed"),
    "return": ("returns", "returning", "returned"),
    "grab": ("grabs", "grabbing", "grabbed"),
    "take": ("takes", "taking", "took", "taken"),
    "pick": ("picks", "picking", "picked"),
    "lift": ("lifts", "lifting", "lifted"),
    "collect": ("collects", "collecting", "collected"),
    "obtain": ("obtains", "obtaining", "obtained"),
    "snatch": ("snatches", "snatching", "snatched"),
    "put": ("puts", "putting"),
    "place": ("places", "placing", "placed"),
    "set": ("sets", "setting"),
    "drop": ("drops", "dropping", "dropped"),
    "leave": ("leaves", "leaving", "left"),
    "store": ("stores", "storing", "stored"),
    "stash": ("stashes", "stashing", "stashed"),
    "lay": ("lays", "laying", "laid"),
    "stack": ("stacks", "stacking", "stacked"),
    "hang": ("hangs", "hanging", "hung"),
    "insert": ("inserts", "inserting", "inserted"),
    "throw": ("throws", "throwing", "threw", "thrown"),
    "toss": ("tosses", "tossing", "tossed"),
    "dump": ("dumps", "dumping", "dumped"),
    "deposit": ("deposits", "depositing", "deposited"),
    "position": ("positions", "positioning", "positioned"),
    "move": ("moves", "moving", "moved"),
    "carry": ("carries", "carrying", "carried"),
    "transfer": ("transfers", "transferring", "transferred"),
    "relocate": ("relocates", "relocating", "relocated"),
    "deliver": ("delivers", "delivering", "delivered"),
    "shift": ("shifts", "shifting", "shifted"),
    "transport": ("transports", "transporting", "transported"),
    "send": ("sends", "sending", "sent"),
    "go": ("goes", "going", "went", "gone"),
    "head": ("heads", "heading", "headed"),
    "walk": ("walks", "walking", "walked"),
    "navigate": ("navigates", "navigating", "navigated"),
    "drive": ("drives", "driving", "drove", "driven"),
    "travel": ("travels", "travelling", "traveling", "travelled", "traveled"),
    "proceed": ("proceeds", "proceeding", "proceeded"),
    "come": ("comes", "coming", "came"),
    "approach": ("approaches", "approaching", "approached"),
    "visit": ("visits", "visiting", "visited"),
    "find": ("finds", "finding", "found"),
    "locate": ("locates", "locating", "located"),
    "look": ("looks", "looking", "looked"),
    "search": ("searches", "searching", "searched"),
    "check": ("checks", "checking", "checked"),
    "inspect": ("inspects", "inspecting", "inspected"),
}

# Frames: PICK (take it in the gripper), FETCH (pick and bring to the person), PUT (place
# somewhere; a static preposition names the target), MOVE (carry somewhere; only a directional
# preposition names the target), GO (navigate only).
PICK_VERBS = frozenset({"grab", "take", "pick", "lift", "collect", "obtain", "snatch"})
FETCH_VERBS = frozenset({"bring", "fetch", "get", "retrieve", "give", "hand", "pass", "return"})
PUT_VERBS = frozenset(
    {
        "put", "place", "set", "drop", "leave", "store", "stash", "lay", "stack", "hang",
        "insert", "throw", "toss", "dump", "deposit", "position", "move", "relocate", "shift",
    }
)  # fmt: skip
MOVE_VERBS = frozenset({"carry", "transfer", "deliver", "transport", "send"})
# Verbs whose target can be a stop on the way: "take the mug to the kitchen and put it in
# the sink" is one move to the sink in the kitchen; "put the cup on the table and then on the
# shelf" is two.
CARRY_VERBS = MOVE_VERBS | {"take", "bring", "get", "fetch", "move"}
GO_VERBS = frozenset(
    {"go", "head", "walk", "navigate", "drive", "travel", "proceed", "come", "approach", "visit",
     "find", "locate", "look", "search", "check", "inspect"}
)  # fmt: skip
# GO verbs that take their target after a preposition ("go to X", "look for X").
GO_PREPOSITIONS = frozenset({"to", "for", "toward", "towards", "into", "over", "up"})
# Fetch-like phrases with the person as subject: "I need the cup", "can I have the keys".
FETCH_PHRASES: tuple[tuple[str, ...], ...] = (
    ("can", "i", "have"), ("could", "i", "have"), ("may", "i", "have"), ("can", "i", "get"),
    ("could", "i", "get"), ("i", "would", "like"), ("i'd", "like"), ("i", "need"),
    ("i", "want"),
)  # fmt: skip

VERB_FORMS: dict[str, str] = {}
for _base, _forms in _FORMS.items():
    VERB_FORMS[_base] = _base
    for _f in _forms:
        VERB_FORMS.setdefault(_f, _base)

# ---- prepositions ----------------------------------------------------------------------
# Directional: the phrase after them is where the object ends up, for every verb.
DIRECTIONAL_PREPS: tuple[tuple[str, ...], ...] = (
    ("into",),
    ("onto",),
    ("to",),
    ("toward",),
    ("towards",),
    ("inside", "of"),
)
# Static: where something is; a target for PUT verbs, a source for the others.
STATIC_PREPS: tuple[tuple[str, ...], ...] = (
    ("in", "front", "of"), ("next", "to"), ("close", "to"), ("on",), ("in",), ("inside",),
    ("at",), ("near",), ("beside",), ("by",), ("under",), ("underneath",), ("beneath",),
    ("behind",), ("above",), ("below",), ("within",), ("over",), ("upon",), ("among",),
    ("between",), ("outside", "of"), ("outside",), ("across", "from"), ("opposite",),
)  # fmt: skip
# Source: where the object comes from, for every verb.
SOURCE_PREPS: tuple[tuple[str, ...], ...] = (
    ("out", "of"),
    ("off", "of"),
    ("from",),
    ("off",),
)
# Longest first, so "next to" wins over "to".
ALL_PREPS: tuple[tuple[str, ...], ...] = tuple(
    sorted(DIRECTIONAL_PREPS + STATIC_PREPS + SOURCE_PREPS, key=len, reverse=True)
)

PARTICLES = frozenset({"up", "down", "back", "over", "away", "out", "along"})
# Words between a noun and its location phrase: "the cup that is on the table".
RELATIVE_WORDS = frozenset(
    {"that", "which", "who", "is", "are", "was", "were", "sitting", "lying", "located",
     "placed", "kept", "resting", "standing", "currently", "right", "now", "stored", "left",
     "found", "somewhere", "over", "there", "just", "hanging", "leaning", "waiting", "sat",
     "stacked", "lies", "sits"}
)  # fmt: skip

DETERMINERS = frozenset(
    {"the", "a", "an", "my", "your", "our", "his", "her", "their", "its", "this", "that",
     "these", "those", "some", "any", "both", "all"}
)  # fmt: skip
SINGULAR_PRONOUNS: tuple[tuple[str, ...], ...] = (
    ("this", "one"),
    ("that", "one"),
    ("it",),
    ("that",),
    ("this",),
    ("one",),
)
PLURAL_PRONOUNS: tuple[tuple[str, ...], ...] = (
    ("both", "of", "them"), ("all", "of", "them"), ("them", "both"), ("them", "all"),
    ("them",), ("those",), ("these",), ("both",),
)  # fmt: skip
# Phrases that mean the person / the start pose.
PERSON_WORDS = frozenset({"me", "us", "you", "here", "myself"})

# ---- fillers and connectors ------------------------------------------------------------
# Politeness and hedges, removed anywhere (longest first).
FILLERS: tuple[tuple[str, ...], ...] = tuple(
    sorted(
        (
            ("please",), ("kindly",), ("pls",), ("plz",),
            ("could", "you"), ("can", "you"), ("would", "you"), ("will", "you"),
            ("would", "you", "mind"), ("do", "you", "mind"), ("would", "you", "be", "able", "to"),
            ("could", "you", "be", "so", "kind", "as", "to"), ("be", "so", "kind", "as", "to"),
            ("i", "need", "you", "to"), ("i", "want", "you", "to"), ("i'd", "like", "you", "to"),
            ("i", "would", "like", "you", "to"), ("i'd", "love", "it", "if", "you", "could"),
            ("i", "would", "appreciate", "it", "if", "you", "could"), ("are", "you", "able", "to"),
            ("i'd", "appreciate", "it", "if", "you", "could"), ("i'd", "like", "it", "if", "you"),
            ("i'd", "be", "grateful", "if", "you", "could"), ("i", "wonder", "if", "you", "could"),
            ("it", "would", "be", "nice", "if", "you", "could"), ("do", "me", "a", "favour", "and"),
            ("do", "me", "a", "favor", "and"),
            ("go", "ahead", "and"), ("help", "me"), ("if", "you", "can"),
            ("if", "you", "could"), ("if", "possible"), ("if", "you", "don't", "mind"),
            ("thanks",), ("thank", "you"), ("hey",), ("hi",), ("ok",), ("okay",), ("so",),
            ("just",), ("quickly",), ("carefully",), ("gently",), ("also",), ("now",),
            ("try", "to"), ("make", "sure", "to"), ("you", "should"),
            ("you", "need", "to"), ("you", "have", "to"), ("you", "must"), ("you", "can"),
            ("i", "need", "your", "help", "to"),
            ("it", "would", "be", "great", "if", "you", "could"),
            ("right", "away"), ("as", "well"), ("real", "quick"), ("immediately",),
            ("for", "a", "moment"), ("too",), ("again",),
        ),
        key=len,
        reverse=True,
    )
)  # fmt: skip
# Clause connectors that keep the order (longest first).
SEQUENCE_CONNECTORS: tuple[tuple[str, ...], ...] = tuple(
    sorted(
        (
            (",",), (".",), (";",), ("!",), ("?",), ("and",), ("then",), ("and", "then"),
            ("after", "that"), ("afterwards",), ("afterward",), ("next",), ("and", "next"),
            ("finally",), ("and", "finally"), ("lastly",), ("later",), ("subsequently",),
            ("once", "done"), ("when", "done"), ("once", "finished"), ("when", "finished"),
            ("once", "you", "are", "done"), ("when", "you", "are", "done"),
            ("once", "that", "is", "done"), ("when", "that", "is", "done"),
            ("once", "you're", "done"), ("when", "you're", "done"),
            ("once", "you", "have", "done", "that"), ("after", "which"), ("plus",),
            ("followed", "by"), ("as", "well", "as"), ("and", "also"), ("and", "after", "that"),
            ("then", "after", "that"), ("and", "afterwards"), ("and", "later"),
            ("once", "that's", "done"), ("when", "that's", "done"), ("and", "lastly"),
            ("second",), ("secondly",), ("and", "second"),
        ),
        key=len,
        reverse=True,
    )
)  # fmt: skip
# "A, but first B" / "A, before that B": B happens before A.
PREPEND_CONNECTORS: tuple[tuple[str, ...], ...] = (
    ("but", "before", "that"),
    ("but", "first"),
    ("before", "that"),
    ("but", "before"),
)
# "A before B": same order; "A after B": B first.
BEFORE_WORDS: tuple[tuple[str, ...], ...] = (("before", "you"), ("before",))
AFTER_WORDS: tuple[tuple[str, ...], ...] = (
    ("after", "you", "have"), ("after", "you've"), ("after", "you"), ("after",),
    ("once", "you", "have"), ("once", "you've"), ("once", "you"), ("once",),
    ("as", "soon", "as", "you", "have"), ("as", "soon", "as", "you"), ("when", "you", "have"),
    ("when", "you"),
)  # fmt: skip
# Dropped at the start of a clause: "first", "to begin", "start by".
FIRST_MARKERS: tuple[tuple[str, ...], ...] = (
    ("first", "of", "all"), ("to", "begin", "with"), ("to", "start", "with"), ("start", "by"),
    ("begin", "by"), ("to", "begin"), ("to", "start"), ("first",), ("firstly",), ("you",),
    ("you", "to"), ("and",), ("then",), ("please",), ("have",), ("i", "want", "to"),
)  # fmt: skip
