"""The long-term benchmark's trial set: rooms, their one scan + memory, and seeded trials.

Work folder layout (everything cached, so a rerun with the same options reuses it):

    WORK/rooms/<room>-s<seed>/          the simulated scan (``dovsg sim scan`` run folder)
    WORK/rooms/<room>-s<seed>/lt-trials/<level>-<k>/   the executable trials of that room
    WORK/rooms/<room>-s<seed>.mem/      the initial memory (version 1), mapped once
    WORK/rebuild/<trial id>/            the rebuild method's fresh scan and map of a trial
    WORK/logs/<trial id>/<method>.json  one episode log per trial and method (resume key)

A trial id is ``<room>-s<seed>/<level>-<k>``. Trial ``k`` of a (room, level) depends only on
(seed, level, k), so ``--trials 20`` extends a ``--trials 2`` set with the same first two.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.errors import DovsgError

ROOMS = ("kitchen", "living_room", "office", "bedroom")
LEVELS = ("minor", "appearance", "positional")
TRIAL_FOLDER = "lt-trials"  # executable trials, reachability on the initial map's grid


class LongtermError(DovsgError):
    """Bad options or a broken work folder for the long-term benchmark."""


@dataclass(frozen=True)
class ScanOptions:
    frames: int = 60
    width: int = 320
    height: int = 240
    map_stride: int = 2


@dataclass(frozen=True, order=True)
class TrialKey:
    index: int  # first, so that sorting runs trial 0 of every room and level first
    room: str
    seed: int
    level: str

    @property
    def room_id(self) -> str:
        return f"{self.room}-s{self.seed}"

    @property
    def id(self) -> str:
        return f"{self.room_id}/{self.level}-{self.index}"

    @staticmethod
    def parse(trial_id: str) -> TrialKey:
        try:
            room_id, name = trial_id.split("/")
            room, seed = room_id.rsplit("-s", 1)
            level, index = name.rsplit("-", 1)
            return TrialKey(int(index), room, int(seed), level)
        except ValueError:
            raise LongtermError(f"malformed trial id {trial_id!r}") from None


def room_list(n: int) -> list[str]:
    """The first ``n`` room types (4 at most: one of each type, as the paper's 4 rooms)."""
    if not 1 <= n <= len(ROOMS):
        raise LongtermError(f"--rooms must be 1..{len(ROOMS)} (one room per type), got {n}")
    return list(ROOMS[:n])


def parse_levels(text: str) -> list[str]:
    levels = [s.strip() for s in text.split(",") if s.strip()]
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad or not levels:
        raise LongtermError(f"--levels: unknown {bad or text!r} (known: {', '.join(LEVELS)})")
    return list(dict.fromkeys(levels))


def trial_keys(
    rooms: Sequence[str], levels: Sequence[str], trials: int, seed: int
) -> list[TrialKey]:
    """Every trial of the set, index-major: a budget-cut run still covers every level."""
    if trials < 1:
        raise LongtermError(f"--trials must be >= 1, got {trials}")
    return sorted(TrialKey(k, r, seed, lv) for r in rooms for lv in levels for k in range(trials))


@dataclass(frozen=True)
class Paths:
    work: Path

    def run(self, room_id: str) -> Path:
        return self.work / "rooms" / room_id

    def memory(self, room_id: str) -> Path:
        return self.work / "rooms" / f"{room_id}.mem"

    def trial(self, key: TrialKey) -> Path:
        return self.run(key.room_id) / TRIAL_FOLDER / f"{key.level}-{key.index}"

    def rebuild(self, key: TrialKey) -> Path:
        return self.work / "rebuild" / key.id

    def log(self, key: TrialKey, method: str) -> Path:
        return self.work / "logs" / key.id / f"{method}.json"

    def scratch(self, key: TrialKey, method: str) -> Path:
        return self.work / "scratch" / key.id / method


def prepare_room(
    paths: Paths, room: str, seed: int, cfg: Config, scan: ScanOptions
) -> dict[str, Any]:
    """Scan and map ``room`` once (skipped when both exist); returns timings."""
    import time

    from dovsg.change.bootstrap import init_memory
    from dovsg.io import open_dataset
    from dovsg.sim.scan import scan_room

    room_id = f"{room}-s{seed}"
    run, mem = paths.run(room_id), paths.memory(room_id)
    out: dict[str, Any] = {"room": room_id}
    if not (run / "scan.json").is_file():
        if run.exists():  # a killed scan: start it again
            import shutil

            shutil.rmtree(run)
        t0 = time.perf_counter()
        scan_room(room, seed, run, cfg, frames=scan.frames, width=scan.width, height=scan.height)
        out["scan_s"] = round(time.perf_counter() - t0, 2)
    if not (mem / "memory.json").is_file():
        reader = open_dataset(run)
        t0 = time.perf_counter()
        _, summary = init_memory(
            reader, mem, cfg, "oracle", list(range(0, len(reader), scan.map_stride))
        )
        out["map_s"] = round(time.perf_counter() - t0, 2)
        out["objects"] = summary["objects"]
    return out


def known_in_map(memory: Path, run: Path) -> Callable[[str], bool]:
    """``known(gt_id)``: the initial map holds the instance (a map object with the same label
    whose centroid lies within 5 cm of the instance's box in the scan's ground truth). The
    trials' objects and destinations must be known; an Appearance trial's modified object is
    new by design and exempt (``dovsg.sim.trials``)."""
    points = map_points(memory, run)
    return lambda gt_id: points(gt_id) is not None


def map_points(memory: Path, run: Path) -> Callable[[str], Any]:
    """``points(gt_id)``: the voxel centres of the initial map's object for the instance (as
    :func:`known_in_map` matches them; the largest when several), or None."""
    match = map_objects(memory, run)

    def points(gt_id: str) -> Any:
        obj = match(gt_id)
        return None if obj is None else obj.voxels.centres()

    return points


def grounds_in_map(memory: Path, run: Path, cfg: Config) -> Callable[[str, str], bool]:
    """``grounds(phrase, gt_id)``: the executor's grounding of ``phrase`` on the initial map
    (its objects, scene graph and text encoder, as every method starts task 1) picks the map
    object of that instance (:func:`map_objects`)."""
    from dovsg.eval.longterm.episode import text_encoder
    from dovsg.memory import load_memory
    from dovsg.planning.grounding import Grounded, ground

    snap = load_memory(memory, 1, keyframes=False)
    match = map_objects(memory, run)

    def grounds(phrase: str, gt_id: str) -> bool:
        obj = match(gt_id)
        if obj is None:
            return False
        got = ground(phrase, snap.objects, snap.graph, text_encoder(cfg), cfg.grounding, cfg.graph)
        return isinstance(got, Grounded) and got.id == obj.id

    return grounds


def map_objects(memory: Path, run: Path) -> Callable[[str], Any]:
    """``match(gt_id)``: the initial map's object for the instance (same label, centroid within
    5 cm of its true box; the largest when several), or None."""
    from dovsg.memory import load_memory

    snap = load_memory(memory, 1, keyframes=False)
    objs = [o for o in snap.objects if len(o.voxels)]
    cents = [(o.label, o.centroid()) for o in objs]
    gt = json.loads((run / "gt" / "scene_graph.json").read_text(encoding="utf-8"))
    boxes = {
        n["id"]: (n["label"], np.asarray(n["bbox_min"]) - 0.05, np.asarray(n["bbox_max"]) + 0.05)
        for n in gt["nodes"]
        if n.get("bbox_min") is not None
    }

    memo: dict[str, Any] = {}

    def match(gt_id: str) -> Any:
        if gt_id not in memo:
            memo[gt_id] = _match(gt_id)
        return memo[gt_id]

    def _match(gt_id: str) -> Any:
        if gt_id not in boxes:
            return None
        label, lo, hi = boxes[gt_id]
        hits = [
            o
            for o, (lab, c) in zip(objs, cents, strict=True)
            if lab == label and np.all(c >= lo) and np.all(c <= hi)
        ]
        if not hits:
            return None
        return max(hits, key=lambda o: len(o.voxels))

    return match


_VOXELS: dict[str, list[Any]] = {}


def _map_voxels(memory: Path) -> list[Any]:
    """The initial map's voxel sets (one list per memory: it keys the trials' reach cache)."""
    from dovsg.memory import load_memory

    key = str(Path(memory).resolve())
    if key not in _VOXELS:
        _VOXELS[key] = [o.voxels for o in load_memory(memory, 1, keyframes=False).objects]
    return _VOXELS[key]


_FLOORS: dict[str, Any] = {}


def _map_floor(memory: Path, cfg: Config) -> Any:
    """The initial map's floor cells (the executor's free-space evidence), once per memory."""
    from dovsg.eval.longterm.episode import floor_of

    key = str(Path(memory).resolve())
    if key not in _FLOORS:
        _FLOORS[key] = floor_of(memory, cfg)
    return _FLOORS[key]


def ensure_trials(
    paths: Paths, room: str, seed: int, level: str, count: int, cfg: Config
) -> list[Path]:
    """The room's first ``count`` executable trials of ``level`` (generated when missing)."""
    from dovsg.sim.trial_cache import current_trial
    from dovsg.sim.trials import generate_trials

    room_id = f"{room}-s{seed}"
    run = paths.run(room_id)
    points = map_points(paths.memory(room_id), run)

    def known(gt_id: str) -> bool:
        return points(gt_id) is not None

    grounds = grounds_in_map(paths.memory(room_id), run, cfg)
    voxels = _map_voxels(paths.memory(room_id))
    floor = _map_floor(paths.memory(room_id), cfg)
    out = []
    for k in range(count):
        trial = run / TRIAL_FOLDER / f"{level}-{k}" / "trial.json"
        if not current_trial(trial.parent):
            generate_trials(
                run,
                level,
                1,
                seed,
                cfg,
                executable=True,
                folder=TRIAL_FOLDER,
                first=k,
                known=known,
                nav_voxels=voxels,
                nav_floor=floor,
                nav_points=points,
                grounds=grounds,
            )
        out.append(trial)
    return out


def read_trial(path: Path) -> dict[str, Any]:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LongtermError(f"{path}: unreadable trial ({exc})") from None
    if data.get("schema") != "dovsg.sim_trial" or "start" not in data:
        raise LongtermError(f"{path}: not an executable dovsg.sim_trial (no start pose)")
    return data


__all__ = [
    "LEVELS",
    "ROOMS",
    "LongtermError",
    "Paths",
    "ScanOptions",
    "TrialKey",
    "ensure_trials",
    "grounds_in_map",
    "known_in_map",
    "map_objects",
    "map_points",
    "parse_levels",
    "prepare_room",
    "read_trial",
    "room_list",
    "trial_keys",
]
