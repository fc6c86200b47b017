"""Synonyms and easily confused classes, per class name.

Two uses: the oracle back end replaces a label by one of these to imitate an open-vocabulary
detector's naming noise, and the mapping benchmark counts a map label as correct when it is in
the ground-truth class's set (the class itself plus these names).
"""

from __future__ import annotations

SIMILAR: dict[str, tuple[str, ...]] = {
    # small objects (dovsg.sim.objects catalogue)
    "mug": ("cup", "coffee mug"),
    "cup": ("mug", "glass"),
    "toy duck": ("rubber duck", "duck"),
    "teddy bear": ("stuffed animal", "plush toy"),
    "bottle": ("water bottle", "flask"),
    "can": ("soda can", "tin"),
    "apple": ("fruit", "red apple"),
    "orange": ("fruit", "tangerine"),
    "banana": ("fruit", "plantain"),
    "pepper": ("bell pepper", "vegetable"),
    "book": ("notebook", "magazine"),
    "keys": ("key", "keychain"),
    "remote": ("remote control", "controller"),
    "phone": ("cell phone", "smartphone"),
    "plate": ("dish", "saucer"),
    "sponge": ("dish sponge", "scrubber"),
    "tissue box": ("box", "napkin box"),
    "stapler": ("hole punch", "office tool"),
    "pen": ("pencil", "marker"),
    "glasses case": ("case", "pencil case"),
    "candle": ("candle holder", "jar"),
    "bowl": ("dish", "basin"),
    "box": ("container", "carton"),
    "tray": ("plate", "board"),
    "basket": ("bin", "box"),
    "bin": ("trash can", "basket"),
    # furniture and parts
    "table": ("desk", "dining table"),
    "desk": ("table", "work table"),
    "chair": ("stool", "seat"),
    "shelf": ("bookshelf", "rack"),
    "cabinet": ("cupboard", "dresser"),
    "drawer": ("cabinet", "drawer front"),
    "door": ("cabinet door", "panel"),
    "handle": ("knob", "door handle"),
    "knob": ("handle", "button"),
    "fridge": ("refrigerator", "freezer"),
    "sofa": ("couch", "armchair"),
    "bed": ("mattress", "bunk"),
    "wardrobe": ("closet", "cabinet"),
    "counter": ("countertop", "kitchen counter"),
    "bookshelf": ("shelf", "bookcase"),
    "coffee table": ("table", "low table"),
    "side table": ("end table", "table"),
    "nightstand": ("bedside table", "side table"),
    "dresser": ("chest of drawers", "cabinet"),
    "tv stand": ("media console", "cabinet"),
}


def similar_to(label: str) -> tuple[str, ...]:
    """Names a detector may give an instance of ``label`` instead (empty if unknown)."""
    return SIMILAR.get(label, ())


def synonym_set(label: str) -> frozenset[str]:
    """The names counted correct for ``label``: itself and its similar names."""
    return frozenset((label, *similar_to(label)))
