"""The three relation rules (method step 9), each a pure function of one object and its neighbours.

For an object X the parent edge is chosen in this order:

1. **belong** (X is a part): the non-leaf object with the largest share of X's voxels within
   ``belong_radius_m``; ties go to the closer object (a handle's drawer front is closer than
   the cabinet around it). A leaf part's owner has the larger bounding box (a part is a piece
   of its owner): a handle the map keeps where a drawer was closed is never owned by the cup
   that now stands in the pulled-out drawer beside it.
2. **inside**: the innermost (smallest hull) container holding >= ``inside_ratio`` of X's voxels
   in its 3-D hull (swept ``inside_rim_allowance_m`` upwards: fruit heaped in a bowl
   protrudes a little), with X's bottom more than ``support_contact_tol_m`` below the container's
   top (a thin phone lying on a TV stand's top shares its voxel row, yet is on it). A closed
   container (any container not in ``open_containers``: a cabinet, a fridge, furniture owning
   drawers) holds X only where it also covers X from above (its top over >= ``closed_cover``
   of X's footprint): on noisy maps a thin object on a cabinet's top sinks a few cm into the
   top's smeared voxels and falls in the hull, but nothing of the cabinet lies above it.
   Containers are the config's container classes plus every object owning a part. An open
   container's hull is that of its footprint from its bottom to its rim
   (:func:`~dovsg.graph.shapes.prism_hull`): a drawer pulled open is mapped as its front and
   bottom board, whose own hull is a wedge that leaves the upper half of a cup on it outside.
   An open *part* (a drawer) holds what lies in its box continued into its owner's box up to
   the owner's far side (:meth:`RelationRules._drawer_reach`): the views see only the part of
   a drawer that stands out of its furniture.
3. **on** a supporter: an object below X whose surface under X is at most
   ``max_support_gap_m`` below X's bottom and whose surface layer's footprint covers
   > ``footprint_cover`` of X's footprint; smallest gap first. This runs before the floor rule,
   so a book on a shelf 5 cm above the floor is on the shelf.
4. **on** the floor when X's bottom is below ``floor_height_m``; otherwise the floor with rule
   ``unsupported`` (nothing holds it up: a detection floating in the air, or a wall object).

An object's "bottom" and "row" are its *base* (:func:`robust_base`): the lowest voxels but a
few strays that a bleeding mask adds below it.

Why the result is always a tree: every candidate parent of a non-leaf-part object must rank
strictly below it in the total order ``(base voxel row, -box volume, -voxel count, id)`` (a
supporter is lower, a container holds the object so it starts no higher and its box is bigger);
a non-leaf part may also belong to a larger owner that starts above it (a counter mapped as its
top slab), and an owner is then placed against its *cluster* rank (the lowest of it and its
non-leaf parts), so every placement edge lowers the cluster rank and belong edges stay within a
cluster; leaf parts
(handles, knobs) never parent anything. Every chain of edges therefore strictly decreases in
rank and ends at the floor, and because each choice depends only on the object and its
neighbours, a local update can recompute just the affected objects (see :mod:`.build`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ClassesConfig, GraphConfig
from dovsg.geometry.voxels import unpack
from dovsg.graph.shapes import ObjectShape, dilate_cells, in_sorted, shape_from_voxel_keys
from dovsg.mapping.objects import MapObject
from dovsg.types import FLOOR_ID, Edge, Relation

RULE_BELONG = "part-share"
RULE_BELONG_BOX = "part-box"
RULE_INSIDE = "hull"
RULE_SUPPORT = "support"
RULE_FLOOR = "floor"
RULE_UNSUPPORTED = "unsupported"

_EPS = 1e-9


@dataclass(frozen=True)
class ObjectInfo:
    """What is known of an object without reading its voxels: class flags, extent, rank."""

    id: str
    label: str
    is_part: bool
    is_leaf_part: bool
    is_container_class: bool
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    n_voxels: int
    voxel: float
    base: float  # bottom face height without a few stray low voxels (see robust_base)

    @property
    def box_cells(self) -> int:
        """Volume of the bounding box in voxels (exact integers: no float ties)."""
        ext = np.rint((np.asarray(self.hi) - np.asarray(self.lo)) / self.voxel)
        return int(np.prod(np.maximum(ext, 1).astype(np.int64)))

    @property
    def rank(self) -> tuple[int, int, int, str]:
        # ties of the lowest row go to the larger box, not the larger voxel count: a mapped
        # cabinet door and the cabinet both reach the floor row, and the door (the whole front)
        # can hold more voxels than the partly hidden body that owns it
        row = int(np.floor(self.base / self.voxel + 0.5))
        return (row, -self.box_cells, -self.n_voxels, self.id)


def classify(
    label: str, is_part_flag: bool, classes: ClassesConfig, graph: GraphConfig
) -> tuple[bool, bool, bool]:
    """(is_part, is_leaf_part, is_container_class) of a label."""
    name = label.strip().lower()
    is_part = is_part_flag or name in {p.lower() for p in classes.parts}
    leaf = is_part and name in {p.lower() for p in graph.leaf_parts}
    container = name in {c.lower() for c in classes.containers}
    return is_part, leaf, container


def robust_base(keys: NDArray[np.int64], voxel: float, graph: GraphConfig) -> float:
    """Bottom face height of an object, ignoring its ``base_trim_voxels`` lowest voxels (at most
    ``base_trim_share`` of them).

    A mask that bleeds a few pixels onto the face of the board an object rests on gives the
    object a handful of voxels centimetres below its real bottom (a banana on a shelf's bottom
    board then reaches the floor's voxel row, so the board no longer lies below it and the
    banana lands "on the floor"). A chair's leg or a cabinet's plinth holds far more voxels per
    row than the trim, so real bottoms stay where they are.
    """
    n = int(keys.shape[0])
    rows = unpack(keys)[:, 2]
    k = min(int(graph.base_trim_share * n), graph.base_trim_voxels, n - 1)
    row = int(np.partition(rows, k)[k]) if k > 0 else int(rows.min())
    return row * voxel


def object_info(obj: MapObject, classes: ClassesConfig, graph: GraphConfig) -> ObjectInfo:
    lo, hi = obj.bbox()
    part, leaf, cont = classify(obj.label, obj.is_part, classes, graph)
    return ObjectInfo(
        obj.id,
        obj.label,
        part,
        leaf,
        cont,
        (float(lo[0]), float(lo[1]), float(lo[2])),
        (float(hi[0]), float(hi[1]), float(hi[2])),
        len(obj.voxels),
        float(obj.voxels.size),
        robust_base(obj.voxels.keys, float(obj.voxels.size), graph),
    )


def interaction_margin(graph: GraphConfig) -> float:
    """XY distance beyond which two objects cannot influence each other's parent edge."""
    support = (
        graph.support_search_cells + graph.footprint_closing_cells + 2
    ) * graph.footprint_cell_m
    return max(support, graph.belong_radius_m) + _EPS


class RelationRules:
    """Evaluates the rules for any object of one object set.

    ``infos`` gives every object's extent and rank up front (cheap); voxel geometry is read
    lazily from ``objects`` only for the objects a rule actually inspects.
    """

    def __init__(
        self,
        objects: Mapping[str, MapObject],
        infos: Mapping[str, ObjectInfo],
        graph: GraphConfig,
        classes: ClassesConfig,
    ) -> None:
        self.objects = objects
        self.infos = dict(infos)
        self.cfg = graph
        self.classes = classes
        self.ids = list(self.infos)
        self._index = {oid: i for i, oid in enumerate(self.ids)}
        self.lo = np.array([self.infos[i].lo for i in self.ids], dtype=np.float64).reshape(-1, 3)
        self.hi = np.array([self.infos[i].hi for i in self.ids], dtype=np.float64).reshape(-1, 3)
        self._shapes: dict[str, ObjectShape] = {}
        self._cluster: dict[str, tuple[int, int, int, str]] = {}
        self._reach: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    # ---- geometry access --------------------------------------------------------------
    def shape(self, oid: str) -> ObjectShape:
        s = self._shapes.get(oid)
        if s is None:
            obj, info = self.objects[oid], self.infos[oid]
            s = shape_from_voxel_keys(
                oid,
                info.label,
                obj.voxels.keys,
                info.voxel,
                is_part=info.is_part,
                is_leaf_part=info.is_leaf_part,
                is_container_class=info.is_container_class,
                cell=self.cfg.footprint_cell_m,
                closing_cells=self.cfg.footprint_closing_cells,
            )
            self._shapes[oid] = s
        return s

    def near_xy(self, lo: NDArray[np.float64], hi: NDArray[np.float64], margin: float) -> list[str]:
        """Ids whose XY extent comes within ``margin`` of the box [lo, hi]."""
        if not self.ids:
            return []
        ok = np.all(
            (self.lo[:, :2] <= hi[:2] + margin) & (self.hi[:, :2] >= lo[:2] - margin), axis=1
        )
        return [self.ids[i] for i in np.flatnonzero(ok)]

    def _near_3d(self, oid: str, margin: float) -> list[str]:
        i = self._index[oid]
        lo, hi = self.lo[i], self.hi[i]
        ok = np.all((self.lo <= hi + margin) & (self.hi >= lo - margin), axis=1)
        ok[i] = False
        return [self.ids[j] for j in np.flatnonzero(ok)]

    # ---- containers -------------------------------------------------------------------
    def containers(self, owner_edges: Mapping[str, Edge]) -> set[str]:
        """Container classes plus every object that owns a part (leaf parts never contain)."""
        out = {
            i for i, inf in self.infos.items() if inf.is_container_class and not inf.is_leaf_part
        }
        out |= {e.parent for e in owner_edges.values() if e.relation is Relation.BELONG}
        return {c for c in out if c in self.infos and not self.infos[c].is_leaf_part}

    # ---- rule 1: belong -----------------------------------------------------------------
    def owner(self, oid: str, version: int = 0) -> Edge | None:
        info = self.infos[oid]
        if not info.is_part:
            return None
        radius = self.cfg.belong_radius_m
        best: tuple[float, float, tuple[int, int, int, str]] | None = None
        best_id = None
        for cid in self._near_3d(oid, radius):
            c = self.infos[cid]
            if c.is_leaf_part:
                continue
            # a part is a piece of its owner, so the owner is the larger: a handle left where a
            # drawer was closed never belongs to the cup now standing in the pulled-out drawer
            if info.is_leaf_part and not c.box_cells > info.box_cells:
                continue
            # a part's owner starts no higher than it, or (a counter mapped as its top slab over
            # a front of drawers) has the larger box and reaches down to the part's top (what
            # lies in a drawer or on the counter never owns it); owners are then placed by their
            # cluster rank, which keeps the tree (see use_owners)
            if not info.is_leaf_part and (
                c.is_part
                or not (
                    c.rank < info.rank
                    or (c.box_cells > info.box_cells and c.lo[2] <= info.hi[2] + _EPS)
                )
            ):
                continue
            d, _ = self.shape(cid).kdtree.query(
                self.shape(oid).centres, distance_upper_bound=radius + _EPS
            )
            hit = np.isfinite(d)
            share = float(hit.mean())
            if share <= 0:
                continue
            key = (-share, float(d[hit].mean()), c.rank)
            if best is None or key < best:
                best, best_id = key, cid
        if best_id is None:
            return self._box_owner(oid, version) if info.is_leaf_part else None
        return Edge(oid, best_id, Relation.BELONG, RULE_BELONG, version)

    def _box_owner(self, oid: str, version: int) -> Edge | None:
        """The owner of a leaf part no voxel of which lies near another object's (ours): the
        tightest larger non-part-leaf box that holds most of its voxels within the radius.

        A pulled-out drawer seen from above shows its inside and bottom, not its front: the
        handle on the front is re-detected 3 cm before the drawer's box, but its nearest drawer
        voxels (the bottom, the side walls) are 20-30 cm away, and it was placed on the floor.
        """
        info = self.infos[oid]
        radius = self.cfg.belong_radius_m
        pts = self.shape(oid).centres
        best: tuple[float, int, tuple[int, int, int, str]] | None = None
        best_id = None
        for cid in self._near_3d(oid, radius):
            c = self.infos[cid]
            if c.is_leaf_part or not c.box_cells > info.box_cells:
                continue
            lo, hi = np.asarray(c.lo) - radius, np.asarray(c.hi) + radius
            share = float(np.all((pts >= lo) & (pts <= hi), axis=1).mean())
            if share <= 0.5:
                continue
            key = (-share, c.box_cells, c.rank)
            if best is None or key < best:
                best, best_id = key, cid
        if best_id is None:
            return None
        return Edge(oid, best_id, Relation.BELONG, RULE_BELONG_BOX, version)

    def use_owners(self, owner_edges: Mapping[str, Edge]) -> None:
        """Cluster ranks from the belong edges: an owner ranks as its lowest non-leaf part.

        Placing an owner (and only an owner) against its cluster rank keeps the graph a tree
        although a part may belong to an owner that starts above it: every placement edge
        strictly lowers the cluster rank, and belong edges of non-leaf parts stay in a cluster.
        """
        cluster: dict[str, tuple[int, int, int, str]] = {}
        for e in owner_edges.values():
            part = self.infos.get(e.child)
            if e.relation is not Relation.BELONG or part is None or part.is_leaf_part:
                continue
            if e.parent not in self.infos:
                continue
            cur = cluster.get(e.parent, self.infos[e.parent].rank)
            cluster[e.parent] = min(cur, part.rank)
        self._cluster = cluster
        self._reach = {}
        for e in owner_edges.values():
            if e.relation is Relation.BELONG and (box := self._drawer_reach(e.child, e.parent)):
                self._reach[e.child] = box

    def _drawer_reach(
        self, cid: str, owner: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The box an open part (a drawer) holds things in: its own box continued into its
        owner's, along the horizontal axis of the owner's centre, to the owner's far side
        (ours).

        A drawer slides inside its furniture, and the views see only what stands out of it: a
        tv stand's drawer pulled 25 cm shows its front half, and a game controller lying in it
        across the stand's face stuck out of that half's box (7-9 cm of 13) and was "on" the
        stand or the floor. The z range stays the drawer's own.
        """
        c, f = self.infos.get(cid), self.infos.get(owner)
        if c is None or f is None or not c.is_part or c.is_leaf_part or not self._is_open(c):
            return None
        lo, hi = np.array(c.lo, dtype=np.float64), np.array(c.hi, dtype=np.float64)
        flo, fhi = np.asarray(f.lo, dtype=np.float64), np.asarray(f.hi, dtype=np.float64)
        offset = (flo + fhi - lo - hi) / 2
        axis = int(np.argmax(np.abs(offset[:2])))
        if offset[axis] > 0:
            hi[axis] = max(hi[axis], fhi[axis])
        else:
            lo[axis] = min(lo[axis], flo[axis])
        return lo, hi

    def reach_box(self, cid: str) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """:meth:`_drawer_reach` of ``cid`` under the owners last given to :meth:`use_owners`."""
        return self._reach.get(cid)

    def placement_rank(self, oid: str) -> tuple[int, int, int, str]:
        return self._cluster.get(oid, self.infos[oid].rank)

    # ---- rules 2-4: placement -----------------------------------------------------------
    def placement(self, oid: str, containers: set[str], version: int = 0) -> Edge:
        info = self.infos[oid]
        container = self._container(oid, containers)
        if container is not None:
            return Edge(oid, container, Relation.INSIDE, RULE_INSIDE, version)
        supporter = self._supporter(oid)
        if supporter is not None:
            return Edge(oid, supporter, Relation.ON, RULE_SUPPORT, version)
        rule = RULE_FLOOR if info.base < self.cfg.floor_height_m else RULE_UNSUPPORTED
        return Edge(oid, FLOOR_ID, Relation.ON, rule, version)

    def _container(self, oid: str, containers: set[str]) -> str | None:
        info = self.infos[oid]
        best: tuple[float, tuple[int, int, int, str]] | None = None
        best_id = None
        lift = np.array([0.0, 0.0, self.cfg.inside_rim_allowance_m])
        i = self._index[oid]
        near = self._near_3d(oid, self.cfg.inside_rim_allowance_m)
        # drawers whose reach into their furniture meets X
        near += [
            d
            for d, (lo, hi) in self._reach.items()
            if d != oid
            and d not in near
            and np.all((lo <= self.hi[i] + lift[2]) & (hi + lift >= self.lo[i]))
        ]
        for cid in near:
            c = self.infos[cid]
            if cid not in containers or not c.rank < self.placement_rank(oid):
                continue
            # resting on the container's top is "on" it, not in it (a phone on a TV stand)
            if info.base >= c.hi[2] - self.cfg.support_contact_tol_m - _EPS:
                continue
            if not self._is_open(c) and not self._covered_from_above(oid, cid):
                continue
            pts = self.shape(oid).centres
            reach = self._reach.get(cid)
            if reach is not None:
                # a drawer: its reach box is the region that holds things
                in_reach = np.all((pts >= reach[0]) & (pts <= reach[1] + lift), axis=1)
                if in_reach.mean() < self.cfg.inside_ratio - _EPS:
                    continue
                key = (float(np.prod(reach[1] + lift - reach[0])), c.rank)
                if best is None or key < best:
                    best, best_id = key, cid
                continue
            # cheap bound first: the hull lies inside the container's box
            in_box = np.all((pts >= np.asarray(c.lo)) & (pts <= np.asarray(c.hi) + lift), axis=1)
            if in_box.mean() < self.cfg.inside_ratio:
                continue
            # an open container is judged on its footprint between its bottom and its rim: the
            # walls of a drawer pulled open are barely seen, the hull of what is is a wedge
            hull = (
                self.shape(cid).open_hull(self.cfg.inside_rim_allowance_m)
                if self._is_open(c)
                else self.shape(cid).container_hull(self.cfg.inside_rim_allowance_m)
            )
            if hull.contains(pts[in_box]).sum() < self.cfg.inside_ratio * len(pts) - _EPS:
                continue
            key = (hull.volume, c.rank)
            if best is None or key < best:
                best, best_id = key, cid
        return best_id

    def _is_open(self, c: ObjectInfo) -> bool:
        return c.label.strip().lower() in {n.lower() for n in self.cfg.open_containers}

    def _covered_from_above(self, oid: str, cid: str) -> bool:
        """Whether the container has voxels above X over >= ``closed_cover`` of X's footprint
        (their bottoms more than ``support_contact_tol_m`` above X's top: noise on a top board
        under X stays below that)."""
        cfg = self.cfg
        x, s = self.shape(oid), self.shape(cid)
        above = s.centres[:, 2] - s.voxel / 2 > x.hi[2] + cfg.support_contact_tol_m + _EPS
        if not above.any():
            return False
        cells = np.unique(s.voxel_cells[above])
        return float(in_sorted(cells, x.footprint).mean()) >= cfg.closed_cover - _EPS

    def _supporter(self, oid: str) -> str | None:
        cfg = self.cfg
        margin = (cfg.support_search_cells + 1) * cfg.footprint_cell_m
        i = self._index[oid]
        row = self.placement_rank(oid)[0]
        cands = [
            c
            for c in self.near_xy(self.lo[i], self.hi[i], margin)
            if c != oid and not self.infos[c].is_leaf_part and self.infos[c].rank[0] < row
        ]
        if not cands:
            return None
        x = self.shape(oid)
        bottom = self.infos[oid].base
        fp = x.footprint
        around = dilate_cells(fp, cfg.support_search_cells)
        best: tuple[float, float, tuple[int, int, int, str]] | None = None
        best_id = None
        for cid in cands:
            s = self.shape(cid)
            below = in_sorted(around, s.voxel_cells) & (
                s.tops <= bottom + cfg.support_contact_tol_m + _EPS
            )
            if not below.any():
                continue
            surface = float(s.tops[below].max())
            gap = max(bottom - surface, 0.0)
            if gap > cfg.max_support_gap_m + _EPS:
                continue
            layer = (s.tops >= surface - cfg.support_layer_m - _EPS) & (s.tops <= surface + _EPS)
            cover = float(in_sorted(s.surface_footprint(layer), fp).mean())
            if cover <= cfg.footprint_cover:
                continue
            key = (gap, -cover, self.infos[cid].rank)
            if best is None or key < best:
                best, best_id = key, cid
        return best_id
