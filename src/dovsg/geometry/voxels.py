"""A sparse, unbounded voxel hash: the representation of every object in the map.

Voxel keys
----------
A voxel with integer grid index ``(i, j, k) = floor(p / size)`` gets the int64 key::

    key = ((i + OFFSET) << 42) | ((j + OFFSET) << 21) | (k + OFFSET),   OFFSET = 2**20

so each axis has 21 bits and indices in ``[-2**20, 2**20)`` (about +-10 km at 1 cm) pack into a
non-negative int64. Because no field can carry into its neighbour inside that range, the key of
the voxel at offset ``(di, dj, dk)`` is simply ``key + (di << 42) + (dj << 21) + dk``, which makes
the 27-neighbour lookup pure integer arithmetic plus a sorted search. Sorting keys sorts voxels
lexicographically by ``(i, j, k)``.

Coordinates
-----------
The point a voxel stands for is its **centre** ``(index + 0.5) * size`` (the DovSG release used
lower corners, which shifts every object by half a voxel).

VoxelSet
--------
An immutable value: ``keys`` (N,) sorted unique int64, ``colours`` (N, 3) float32 mean RGB in
[0, 1], ``counts`` (N,) int64 observations per voxel, and ``size`` (metres). Every operation
returns a new set; arrays are made read-only. Set operations need equal voxel sizes. Typical use::

    vs = VoxelSet.from_points(world_pts, rgb, size=cfg.voxel.size_m)
    obj = obj.union(vs)                        # count-weighted mean colour
    near = vs.has_neighbour(obj)               # (len(vs),) bool: a voxel of obj within 1 voxel
    overlap = near.mean()                      # the geometric similarity of the method
    gone = obj.difference(removed)             # drop voxels
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import VoxelConfig
from dovsg.errors import DovsgError

BITS = 21
OFFSET = 1 << (BITS - 1)
_MASK = (1 << BITS) - 1
INDEX_MIN = -OFFSET
INDEX_MAX = OFFSET - 1

Keys = NDArray[np.int64]
DEFAULT_SIZE = VoxelConfig().size_m
"""1 cm, ``config.voxel.size_m`` (paper)."""


class VoxelError(DovsgError):
    """Voxel sets that cannot be combined, or points outside the key range."""


# ---- keys ---------------------------------------------------------------------------------
def pack(indices: NDArray[Any]) -> Keys:
    """(N, 3) integer voxel indices -> (N,) int64 keys (see the module docstring)."""
    ijk = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if ijk.size and (ijk.min() < INDEX_MIN or ijk.max() > INDEX_MAX):
        raise VoxelError(
            f"voxel index out of the key range [{INDEX_MIN}, {INDEX_MAX}] "
            f"(got {ijk.min()}..{ijk.max()}); use a larger voxel size or recentre the points"
        )
    shifted = ijk + OFFSET
    return (shifted[:, 0] << (2 * BITS)) | (shifted[:, 1] << BITS) | shifted[:, 2]


def unpack(keys: NDArray[Any]) -> NDArray[np.int64]:
    """(N,) keys -> (N, 3) int64 voxel indices."""
    k = np.asarray(keys, dtype=np.int64).reshape(-1)
    return np.stack([(k >> (2 * BITS)) & _MASK, (k >> BITS) & _MASK, k & _MASK], axis=1) - OFFSET


def point_indices(points: NDArray[Any], size: float) -> NDArray[np.int64]:
    """(N, 3) points -> (N, 3) indices of the voxels containing them (floor division)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise VoxelError("cannot voxelise non-finite points (NaN or inf)")
    return np.floor(pts / size).astype(np.int64)


def point_keys(points: NDArray[Any], size: float) -> Keys:
    """(N, 3) points -> (N,) keys of the voxels containing them (not deduplicated)."""
    return pack(point_indices(points, size))


def neighbour_offsets(radius: int = 1) -> Keys:
    """Key deltas of the (2r+1)^3 voxels around (and including) a voxel, sorted."""
    if radius < 0:
        raise VoxelError(f"neighbour radius must be >= 0, got {radius}")
    r = np.arange(-radius, radius + 1, dtype=np.int64)
    di, dj, dk = np.meshgrid(r, r, r, indexing="ij")
    return np.sort(((di << (2 * BITS)) + (dj << BITS) + dk).reshape(-1))


def column_offsets(radius: int = 1) -> Keys:
    """Key deltas of the (2r+1)^2 neighbour columns (k offset 0) around a voxel."""
    if radius < 0:
        raise VoxelError(f"neighbour radius must be >= 0, got {radius}")
    r = np.arange(-radius, radius + 1, dtype=np.int64)
    di, dj = np.meshgrid(r, r, indexing="ij")
    return ((di << (2 * BITS)) + (dj << BITS)).reshape(-1)


def sorted_lookup(
    sorted_keys: Keys, query: NDArray[Any]
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Membership of ``query`` keys in ``sorted_keys`` (sorted, unique).

    Returns (found, index): ``index`` is the position in ``sorted_keys`` where found, else
    meaningless (clipped into range).
    """
    q = np.asarray(query, dtype=np.int64)
    if sorted_keys.size == 0:
        return np.zeros(q.shape, dtype=bool), np.zeros(q.shape, dtype=np.int64)
    idx = np.searchsorted(sorted_keys, q)
    np.minimum(idx, sorted_keys.size - 1, out=idx)
    return sorted_keys[idx] == q, idx.astype(np.int64)


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


def _as_unit_colours(colours: NDArray[Any] | None, n: int) -> NDArray[np.float32]:
    if colours is None:
        return np.zeros((n, 3), dtype=np.float32)
    c = np.asarray(colours)
    if c.shape != (n, 3):
        raise VoxelError(f"colours must have shape ({n}, 3), got {c.shape}")
    if c.dtype == np.uint8:
        return c.astype(np.float32) / np.float32(255.0)
    return c.astype(np.float32)


def _reduce(
    keys: Keys, colour_sums: NDArray[np.float64], counts: NDArray[np.int64]
) -> tuple[Keys, NDArray[np.float64], NDArray[np.int64]]:
    """Sum colour sums and counts over equal keys; returns sorted unique keys.

    A stable argsort of concatenated sorted runs is a merge (timsort), so unions stay ~linear.
    """
    if keys.size == 0:
        return keys, colour_sums.reshape(0, 3), counts
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    starts = np.flatnonzero(np.concatenate(([True], k[1:] != k[:-1])))
    uk = k[starts]
    sums = np.add.reduceat(colour_sums[order], starts, axis=0)
    cnt = np.add.reduceat(counts[order], starts)
    return uk, sums, cnt


@dataclass(frozen=True, eq=False)
class VoxelSet:
    """Sorted unique voxel keys with mean colour and observation count per voxel.

    Build with :meth:`from_points`, :meth:`from_keys` or :meth:`empty`; never mutate the
    arrays (they are read-only). ``len(vs)`` is the number of voxels.
    """

    keys: Keys
    colours: NDArray[np.float32]
    counts: NDArray[np.int64]
    size: float

    def __post_init__(self) -> None:
        n = self.keys.shape[0]
        if self.keys.ndim != 1 or self.colours.shape != (n, 3) or self.counts.shape != (n,):
            raise VoxelError(
                f"inconsistent voxel arrays: keys {self.keys.shape}, colours "
                f"{self.colours.shape}, counts {self.counts.shape}"
            )
        if not self.size > 0:
            raise VoxelError(f"voxel size must be positive, got {self.size}")

    # ---- construction -----------------------------------------------------------------
    @classmethod
    def empty(cls, size: float) -> VoxelSet:
        return cls._make(
            np.zeros(0, np.int64), np.zeros((0, 3), np.float64), np.zeros(0, np.int64), size
        )

    @classmethod
    def from_points(
        cls,
        points: NDArray[Any],
        colours: NDArray[Any] | None = None,
        size: float = DEFAULT_SIZE,
    ) -> VoxelSet:
        """Voxelise (N, 3) points; each point is one observation of its voxel.

        ``colours`` (N, 3) uint8 (0-255) or float in [0, 1]; the voxel colour is their mean.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cols = _as_unit_colours(colours, pts.shape[0]).astype(np.float64)
        keys = point_keys(pts, size)
        return cls._make(*_reduce(keys, cols, np.ones(keys.shape[0], np.int64)), size)

    @classmethod
    def from_keys(
        cls,
        keys: NDArray[Any],
        colours: NDArray[Any] | None = None,
        counts: NDArray[Any] | None = None,
        size: float = DEFAULT_SIZE,
    ) -> VoxelSet:
        """From keys in any order, possibly repeated (repeats merge count-weighted)."""
        k = np.asarray(keys, dtype=np.int64).reshape(-1)
        n = k.shape[0]
        c = np.ones(n, np.int64) if counts is None else np.asarray(counts, np.int64).reshape(-1)
        if c.shape != (n,) or (n and c.min() < 1):
            raise VoxelError(f"counts must be ({n},) positive integers, got shape {c.shape}")
        cols = _as_unit_colours(colours, n).astype(np.float64)
        return cls._make(*_reduce(k, cols * c[:, None], c), size)

    @classmethod
    def from_arrays(cls, arrays: dict[str, NDArray[Any]]) -> VoxelSet:
        """Inverse of :meth:`to_arrays` (for ``.npz`` storage)."""
        try:
            size = float(np.asarray(arrays["size"]).reshape(()))
            return cls.from_keys(arrays["keys"], arrays["colours"], arrays["counts"], size)
        except KeyError as exc:
            raise VoxelError(f"voxel arrays lack {exc.args[0]!r}") from None

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        return {
            "keys": self.keys,
            "colours": self.colours,
            "counts": self.counts,
            "size": np.array(self.size),
        }

    @classmethod
    def _make(
        cls, keys: Keys, colour_sums: NDArray[np.float64], counts: NDArray[np.int64], size: float
    ) -> VoxelSet:
        cols = (colour_sums / np.maximum(counts, 1)[:, None]).astype(np.float32)
        return cls(
            _readonly(np.ascontiguousarray(keys, np.int64)),
            _readonly(cols),
            _readonly(np.ascontiguousarray(counts, np.int64)),
            float(size),
        )

    # ---- views ------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.keys.shape[0])

    def __repr__(self) -> str:
        return f"VoxelSet({len(self)} voxels, size={self.size} m)"

    def indices(self) -> NDArray[np.int64]:
        """(N, 3) integer voxel indices."""
        return unpack(self.keys)

    def centres(self) -> NDArray[np.float64]:
        """(N, 3) voxel-centre coordinates in metres."""
        return (self.indices().astype(np.float64) + 0.5) * self.size

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lowest and highest voxel centre (raises on an empty set); read-only arrays.

        Computed once per set (the arrays never change): a memory update asks every map
        object's bounds several times, most of them untouched since the last update."""
        cached = self.__dict__.get("_bounds")
        if cached is not None:
            return cached
        if not len(self):
            raise VoxelError("an empty voxel set has no bounds")
        c = self.centres()
        out = (_readonly(c.min(axis=0)), _readonly(c.max(axis=0)))
        object.__setattr__(self, "_bounds", out)
        return out

    def equals(self, other: VoxelSet) -> bool:
        """Same voxels, counts and (to float32 precision) colours."""
        return (
            self.size == other.size
            and np.array_equal(self.keys, other.keys)
            and np.array_equal(self.counts, other.counts)
            and np.allclose(self.colours, other.colours, atol=1e-5)
        )

    def select(self, mask_or_index: NDArray[Any]) -> VoxelSet:
        """The voxels picked by a boolean mask or an index array (order is restored)."""
        sel = np.asarray(mask_or_index)
        if sel.dtype == bool:
            if sel.shape != self.keys.shape:
                raise VoxelError(f"mask shape {sel.shape} != ({len(self)},)")
            idx = np.flatnonzero(sel)
        else:
            idx = np.unique(sel.astype(np.int64))
        return VoxelSet(
            _readonly(self.keys[idx]),
            _readonly(self.colours[idx]),
            _readonly(self.counts[idx]),
            self.size,
        )

    # ---- membership -------------------------------------------------------------------
    def contains_keys(self, keys: NDArray[Any]) -> NDArray[np.bool_]:
        """(M,) bool: which of ``keys`` are voxels of this set."""
        return sorted_lookup(self.keys, keys)[0]

    def contains_points(self, points: NDArray[Any]) -> NDArray[np.bool_]:
        """(M,) bool: which points fall inside a voxel of this set."""
        return self.contains_keys(point_keys(points, self.size))

    def lookup(self, keys: NDArray[Any]) -> NDArray[np.int64]:
        """Row of each key in this set, -1 where absent."""
        found, idx = sorted_lookup(self.keys, keys)
        return np.where(found, idx, -1)

    def has_neighbour(self, other: VoxelSet | NDArray[Any], radius: int = 1) -> NDArray[np.bool_]:
        """(len(self),) bool: does ``other`` hold a voxel within ``radius`` voxels (Chebyshev)?

        ``radius=1`` is the 27-neighbourhood (delta_nn = one voxel of the method). ``other`` is a
        VoxelSet of the same size or an array of sorted unique keys.
        """
        return self.neighbour_counts(other, radius) > 0

    def neighbour_counts(
        self, other: VoxelSet | NDArray[Any], radius: int = 1
    ) -> NDArray[np.int64]:
        """(len(self),) number of voxels of ``other`` within ``radius`` voxels of each voxel."""
        target = self._keys_of(other)
        out = np.zeros(len(self), dtype=np.int64)
        if target.size == 0 or not len(self):
            return out
        # Voxels differing only in k have consecutive keys, so each (di, dj) column of the
        # neighbourhood is one key range [q - r, q + r]: (2r+1)^2 range counts, not (2r+1)^3.
        for delta in column_offsets(radius):
            q = self.keys + delta
            lo = np.searchsorted(target, q - radius, side="left")
            hi = np.searchsorted(target, q + radius, side="right")
            out += hi - lo
        return out

    def dilate(self, radius: int = 1) -> VoxelSet:
        """Every voxel within ``radius`` of this set (colours and counts of new ones are 0/1)."""
        k = (self.keys[:, None] + neighbour_offsets(radius)[None, :]).reshape(-1)
        return VoxelSet.from_keys(k, size=self.size)

    # ---- set algebra ------------------------------------------------------------------
    def union(self, other: VoxelSet) -> VoxelSet:
        """All voxels of both; shared voxels add counts and average colours by count.

        Both key arrays are sorted, so this is a merge (one sorted search of ``other`` in
        ``self`` and an insert), not a re-sort of the concatenation.
        """
        self._check(other)
        found, idx = sorted_lookup(self.keys, other.keys)
        counts = self.counts.copy()
        sums = self.colours.astype(np.float64) * self.counts[:, None]
        shared = idx[found]  # unique, since other's keys are
        counts[shared] += other.counts[found]
        sums[shared] += other.colours[found].astype(np.float64) * other.counts[found, None]
        new = ~found
        at = np.searchsorted(self.keys, other.keys[new])
        keys = np.insert(self.keys, at, other.keys[new])
        counts = np.insert(counts, at, other.counts[new])
        sums = np.insert(
            sums, at, other.colours[new].astype(np.float64) * other.counts[new, None], axis=0
        )
        return VoxelSet._make(keys, sums, counts, self.size)

    def merge(self, other: VoxelSet) -> VoxelSet:
        """Alias of :meth:`union` (the fusion step's name for it)."""
        return self.union(other)

    def difference(self, other: VoxelSet | NDArray[Any]) -> VoxelSet:
        """Voxels of this set that are not in ``other`` (a set or sorted unique keys)."""
        return self.select(~sorted_lookup(self._keys_of(other), self.keys)[0])

    def intersection(self, other: VoxelSet | NDArray[Any]) -> VoxelSet:
        """Voxels of this set that are also in ``other`` (this set's colours and counts)."""
        return self.select(sorted_lookup(self._keys_of(other), self.keys)[0])

    def transformed(self, transform: NDArray[Any]) -> VoxelSet:
        """Re-voxelise the centres moved by a 4x4 rigid transform (counts/colours carried)."""
        c = self.centres() @ np.asarray(transform)[:3, :3].T + np.asarray(transform)[:3, 3]
        return VoxelSet.from_keys(point_keys(c, self.size), self.colours, self.counts, self.size)

    # ---- helpers ----------------------------------------------------------------------
    def _check(self, other: VoxelSet) -> None:
        if not np.isclose(self.size, other.size, rtol=0, atol=1e-12):
            raise VoxelError(f"voxel sizes differ: {self.size} m vs {other.size} m")

    def _keys_of(self, other: VoxelSet | NDArray[Any]) -> Keys:
        if isinstance(other, VoxelSet):
            self._check(other)
            return other.keys
        return np.asarray(other, dtype=np.int64)
