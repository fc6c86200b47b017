"""What every dataset reader shares: frame selection, image/pose loading and validation.

Readers yield :class:`~dovsg.types.RGBDFrame` lazily; nothing is loaded until a frame is asked
for. Every problem with the input is raised as :class:`~dovsg.errors.DatasetError` naming the
file and the problem.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from dovsg.errors import DatasetError
from dovsg.types import Intrinsics, Pose, RGBDFrame

ORTHONORMAL_TOLERANCE = 1e-3
"""Rotations off by more than this are rejected; smaller errors are re-orthonormalised."""


@dataclass(frozen=True)
class FrameSelection:
    """A ``START:STOP:STRIDE`` range over frame indices (Python slice semantics)."""

    start: int | None = None
    stop: int | None = None
    stride: int = 1

    @classmethod
    def parse(cls, text: str | None) -> FrameSelection:
        if text is None or text.strip() in {"", ":"}:
            return cls()
        parts = text.split(":")
        if len(parts) > 3:
            raise ValueError(f"frame range {text!r} must be START:STOP:STRIDE")
        try:
            nums = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise ValueError(f"frame range {text!r} must hold integers") from None
        if len(nums) == 1:  # a single index
            assert nums[0] is not None
            return cls(nums[0], nums[0] + 1, 1)
        stride = nums[2] if len(nums) == 3 and nums[2] is not None else 1
        if stride <= 0:
            raise ValueError(f"frame stride must be positive in {text!r}")
        return cls(nums[0], nums[1], stride)

    def indices(self, n: int) -> range:
        return range(n)[slice(self.start, self.stop, self.stride)]

    def __str__(self) -> str:
        s = "" if self.start is None else str(self.start)
        e = "" if self.stop is None else str(self.stop)
        return f"{s}:{e}:{self.stride}"


class DatasetReader(abc.ABC):
    """A folder of RGB-D frames in one known layout."""

    format_name: ClassVar[str]
    description: ClassVar[str]

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(self.root, "not a folder (or does not exist)")

    @classmethod
    @abc.abstractmethod
    def detect(cls, root: Path) -> bool:
        """Whether ``root`` looks like this layout (cheap: file names only)."""

    @abc.abstractmethod
    def __len__(self) -> int: ...

    @abc.abstractmethod
    def frame(self, index: int) -> RGBDFrame:
        """Load frame ``index`` (0-based position in the sequence)."""

    @property
    @abc.abstractmethod
    def has_poses(self) -> bool: ...

    @property
    @abc.abstractmethod
    def intrinsics(self) -> Intrinsics:
        """Intrinsics of the depth-registered colour camera (of frame 0 if they vary)."""

    def frames(self, selection: FrameSelection | str | None = None) -> Iterator[RGBDFrame]:
        if not isinstance(selection, FrameSelection):
            selection = FrameSelection.parse(selection)
        for i in selection.indices(len(self)):
            yield self.frame(i)

    def _check_index(self, index: int) -> None:
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} out of range 0..{len(self) - 1} in {self.root}")


# ---- loading helpers ---------------------------------------------------------------------


def require_file(path: Path, what: str) -> Path:
    if not path.is_file():
        raise DatasetError(path, f"missing {what}")
    return path


def read_color(path: Path) -> NDArray[np.uint8]:
    """An 8-bit RGB image; truncated or undecodable files are errors, not partial images."""
    require_file(path, "colour image")
    try:
        with Image.open(path) as im:
            im.load()
            rgb = im.convert("RGB")
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise DatasetError(path, f"cannot decode colour image ({exc})") from None
    return np.asarray(rgb, dtype=np.uint8)


def read_depth_image(path: Path, scale: float, invalid: tuple[int, ...] = (0,)) -> NDArray[Any]:
    """A 16-bit depth PNG in units of 1/scale metres -> float32 metres (0 = invalid)."""
    require_file(path, "depth image")
    try:
        with Image.open(path) as im:
            im.load()
            raw = np.asarray(im)
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise DatasetError(path, f"cannot decode depth image ({exc})") from None
    if raw.ndim != 2:
        raise DatasetError(path, f"depth must be single-channel, got shape {raw.shape}")
    if not np.issubdtype(raw.dtype, np.integer):
        raise DatasetError(path, f"depth must be integer millimetre-like units, got {raw.dtype}")
    return depth_units_to_metres(raw, scale, invalid)


def depth_units_to_metres(
    raw: NDArray[Any], scale: float, invalid: tuple[int, ...] = (0,)
) -> NDArray[np.float32]:
    depth = raw.astype(np.float32) / np.float32(scale)
    for v in invalid:
        depth[raw == v] = 0.0
    return depth


def read_matrix(path: Path, shape: tuple[int, int], what: str) -> NDArray[np.float64]:
    require_file(path, what)
    try:
        values = np.loadtxt(path, dtype=np.float64, ndmin=1).reshape(-1)
    except (ValueError, OSError) as exc:
        raise DatasetError(path, f"cannot parse {what} ({exc})") from None
    rows, cols = shape
    if values.size != rows * cols:
        raise DatasetError(path, f"{what} must hold {rows}x{cols} numbers, found {values.size}")
    return values.reshape(shape)


def validate_pose(matrix: NDArray[Any], source: Path | str, what: str = "pose") -> Pose:
    """Check a 4x4 rigid transform; re-orthonormalise rotations with tiny numerical error."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (3, 4):
        m = np.vstack([m, [0.0, 0.0, 0.0, 1.0]])
    if m.shape != (4, 4):
        raise DatasetError(source, f"{what} must be 4x4, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise DatasetError(source, f"{what} holds non-finite values (nan/inf)")
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
        raise DatasetError(source, f"{what} last row must be [0 0 0 1], got {m[3].tolist()}")
    r = m[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > ORTHONORMAL_TOLERANCE:
        raise DatasetError(source, f"{what} rotation is not orthonormal (error {err:.2e} > 1e-3)")
    if np.linalg.det(r) < 0:
        raise DatasetError(source, f"{what} rotation is a reflection (det < 0)")
    if err > 0:
        u, _, vt = np.linalg.svd(r)
        m = m.copy()
        m[:3, :3] = u @ vt
    return m


def check_sizes(color_path: Path, rgb: NDArray[Any], depth: NDArray[Any]) -> None:
    if rgb.shape[:2] != depth.shape[:2]:
        raise DatasetError(
            color_path,
            f"colour is {rgb.shape[1]}x{rgb.shape[0]} but depth is "
            f"{depth.shape[1]}x{depth.shape[0]}",
        )


def check_intrinsics(source: Path, intr: Intrinsics, width: int, height: int) -> None:
    if (intr.width, intr.height) != (width, height):
        raise DatasetError(
            source,
            f"intrinsics are for {intr.width}x{intr.height} but images are {width}x{height}",
        )


def intrinsics_from_k(source: Path, k: NDArray[Any], width: int, height: int) -> Intrinsics:
    try:
        return Intrinsics.from_matrix(k, width, height)
    except ValueError as exc:
        raise DatasetError(source, f"invalid intrinsics ({exc})") from None


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file without decoding its pixels."""
    require_file(path, "image")
    try:
        with Image.open(path) as im:
            return int(im.size[0]), int(im.size[1])
    except (UnidentifiedImageError, OSError) as exc:
        raise DatasetError(path, f"cannot read image header ({exc})") from None


def sorted_numbered(paths: list[Path]) -> list[Path]:
    """Sort by the integer in the file name (frame2 before frame10)."""

    def key(p: Path) -> tuple[int, str]:
        digits = "".join(ch for ch in p.name.split(".")[0] if ch.isdigit())
        return (int(digits) if digits else -1, p.name)

    return sorted(paths, key=key)
