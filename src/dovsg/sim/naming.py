"""How an instruction names an object of a simulated room.

An object is named by its class when the class is unique in the room, else by colour + class
when that pair is ("the red pepper"), else by its support when that is unambiguous and the
robot's grounding finds it ("the cup on the desk"), else by colour, class and support when that
triple is ("the white cup on the desk": a blue cup stands on the desk too). Furniture is named
by class only. Objects no rule names take no part in a trial.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence

import numpy as np

from dovsg.sim.world import Instance, SimWorld

COLOUR_NAMES = {
    "red": (0.8, 0.15, 0.1),
    "orange": (1.0, 0.55, 0.1),
    "yellow": (0.95, 0.85, 0.2),
    "green": (0.2, 0.6, 0.25),
    "blue": (0.15, 0.35, 0.8),
    "purple": (0.5, 0.2, 0.6),
    "pink": (0.9, 0.5, 0.6),
    "brown": (0.55, 0.35, 0.2),
    "black": (0.08, 0.08, 0.1),
    "white": (0.93, 0.93, 0.93),
    "grey": (0.6, 0.6, 0.62),
}


def colour_name(rgba: list[float]) -> str:
    names = list(COLOUR_NAMES)
    ref = np.array([COLOUR_NAMES[n] for n in names])
    return names[int(np.argmin(((ref - np.asarray(rgba[:3])) ** 2).sum(axis=1)))]


def object_colours(world: SimWorld) -> dict[str, str]:
    """gt id -> the colour name of each object (:func:`colour_name` of its spec's rgba)."""
    return {
        i.gt_id: colour_name(world.spec.object_by_key(i.key).rgba)
        for i in world.instances
        if i.category == "object"
    }


def instruction_names(world: SimWorld) -> dict[str, str]:
    """gt id -> how an instruction names it: the class, or colour + class when the class repeats.

    Objects neither name picks out alone are left out (and so never take part in a trial);
    furniture is named by class only.
    """
    objects = [i for i in world.instances if i.category == "object"]
    colour = object_colours(world)
    by_label = Counter(i.label for i in objects)
    by_colour = Counter((colour[i.gt_id], i.label) for i in objects)
    names = {}
    for i in objects:
        if by_label[i.label] == 1:
            names[i.gt_id] = i.label
        elif by_colour[(colour[i.gt_id], i.label)] == 1:
            names[i.gt_id] = f"{colour[i.gt_id]} {i.label}"
    furniture = Counter(i.label for i in world.instances if i.category == "furniture")
    for i in world.instances:
        if i.category == "furniture" and furniture[i.label] == 1:
            names[i.gt_id] = i.label
    return names


Grounds = Callable[[str, str], bool]  # (phrase, gt id): the phrase grounds to that instance


def support_names(
    instances: Sequence[Instance],
    parents: dict[str, tuple[str, str]],
    named: dict[str, str],
    grounds: Grounds | None = None,
    colours: dict[str, str] | None = None,
) -> dict[str, str]:
    """gt id -> "<label> on the <support>" for objects ``named`` leaves out (a duplicated
    label, equal colours): the object stands on a piece of furniture ``named`` names, no other
    object with its label stands on that one (the instruction is unambiguous in the room), and
    ``grounds(phrase, gt_id)`` (the robot's grounding of the phrase on its map, when given)
    finds this very object. ``parents``: gt id -> (parent gt id, relation).

    With ``colours`` (gt id -> colour name, :func:`object_colours`), an object whose label
    repeats on its support but whose colour does not there is named "<colour> <label> on the
    <support>" (a white and a blue cup on the desk, a white one on the shelf: "the white cup on
    the desk"), under the same grounding test."""
    furniture = {i.gt_id for i in instances if i.category == "furniture" and i.gt_id in named}
    objects = [i for i in instances if i.category == "object"]
    pairs = Counter((i.label, parents.get(i.gt_id, ("", ""))[0]) for i in objects)
    hue = colours or {}
    triples = Counter(
        (hue.get(i.gt_id), i.label, parents.get(i.gt_id, ("", ""))[0]) for i in objects
    )
    out: dict[str, str] = {}
    for i in objects:
        parent, relation = parents.get(i.gt_id, ("", ""))
        if i.gt_id in named or relation != "on" or parent not in furniture:
            continue
        if pairs[(i.label, parent)] == 1:
            phrase = f"{i.label} on the {named[parent]}"
        elif i.gt_id in hue and triples[(hue[i.gt_id], i.label, parent)] == 1:
            phrase = f"{hue[i.gt_id]} {i.label} on the {named[parent]}"
        else:
            continue
        if grounds is None or grounds(phrase, i.gt_id):
            out[i.gt_id] = phrase
    return out


__all__ = [
    "COLOUR_NAMES",
    "Grounds",
    "colour_name",
    "instruction_names",
    "object_colours",
    "support_names",
]
