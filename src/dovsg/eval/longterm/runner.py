"""Runs the long-term benchmark: rooms prepared once, then one job per (trial, method) in
parallel worker processes, resumable and bounded by a time budget.

- Resume: an episode whose log exists under ``WORK/logs`` is read, not rerun. A crashed
  episode writes ``<method>.error.json`` instead (rerun next time) and counts as a failed
  trial in this run's rates (no attempts, long-term failure), so crashes never raise a rate.
- Parallel: ``workers`` spawned processes (each loads the simulator and the text encoder once).
  Rooms are prepared first (one job per room: scan, map, trials); then episodes, trial index
  first, so that a budget-cut run still covers every level and method.
- Budget: no job starts after ``budget_minutes``; running ones finish, and the results say how
  many episodes ran, were reused, were skipped.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.errors import DovsgError
from dovsg.eval.benchio import single_thread_worker
from dovsg.eval.longterm.methods import LOCALISATION, METHODS
from dovsg.eval.longterm.trialset import (
    LongtermError,
    Paths,
    ScanOptions,
    TrialKey,
    ensure_trials,
    prepare_room,
    trial_keys,
)
from dovsg.fsutil import atomic_write_json
from dovsg.sim.trial_cache import current_trial

Progress = Callable[[str], None]


def _room_job(
    work: str,
    room: str,
    seed: int,
    levels: list[str],
    trials: int,
    cfg_d: dict[str, Any],
    scan_d: dict[str, Any],
) -> dict[str, Any]:
    cfg = Config.from_dict(cfg_d)
    paths = Paths(Path(work))
    t0 = time.perf_counter()
    info = prepare_room(paths, room, seed, cfg, ScanOptions(**scan_d))
    missing: dict[str, str] = {}
    for lv in levels:  # trials 0 .. trials-1 of each level (the earlier ones are on disk)
        try:
            ensure_trials(paths, room, seed, lv, trials, cfg)
        except DovsgError as exc:
            missing[TrialKey(trials - 1, room, seed, lv).id] = str(exc)[:300]
    info["missing_trials"] = missing
    info["wall_s"] = round(time.perf_counter() - t0, 2)
    return info


def _episode_job(
    work: str,
    trial_id: str,
    method: str,
    cfg_d: dict[str, Any],
    scan_d: dict[str, Any],
    localisation: str,
) -> dict[str, Any]:
    from dovsg.eval.longterm.episode import run_episode

    cfg = Config.from_dict(cfg_d)
    paths = Paths(Path(work))
    key = TrialKey.parse(trial_id)
    out = paths.log(key, method)
    err = out.with_name(f"{method}.error.json")
    try:
        log = run_episode(paths, key, method, cfg, ScanOptions(**scan_d), localisation)
    except Exception as exc:  # a crash is logged and counted as a failure, not hidden
        atomic_write_json(
            err,
            {
                **failed_log(key, method),
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()[-4000:],
            },
        )
        return json.loads(err.read_text(encoding="utf-8"))
    log["load_avg"] = list(os.getloadavg())
    log["trial_sha256"] = trial_digest(paths.trial(key) / "trial.json")
    atomic_write_json(out, log)
    if err.exists():
        err.unlink()
    return log


def failed_log(key: TrialKey, method: str) -> dict[str, Any]:
    """The log of an episode that crashed: a failed trial with no attempts."""
    return {
        "schema": "dovsg.longterm_episode",
        "version": 1,
        "trial": key.id,
        "room": key.room,
        "level": key.level,
        "index": key.index,
        "method": method,
        "tasks": [],
        "skills": {"nav": [0, 0], "pick": [0, 0], "place": [0, 0]},
        "longterm": False,
        "update_s": [],
        "update_cpu_s": [],
        "memory_bytes": 0,
        "scores_after_task1": None,
    }


def trial_digest(trial_json: Path) -> str | None:
    """SHA-256 of a trial file, None when it is missing: the key an episode log keeps of the
    trial it ran (a trial drawn again by newer checks makes the old logs stale)."""
    try:
        return hashlib.sha256(trial_json.read_bytes()).hexdigest()
    except OSError:
        return None


def read_log(path: Path, trial_sha256: str | None = None) -> dict[str, Any] | None:
    """A finished episode's log, or None when absent, unreadable or (with ``trial_sha256``)
    run on another draw of its trial: then it is rerun."""
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if data.get("schema") != "dovsg.longterm_episode":
        return None
    if trial_sha256 is not None and data.get("trial_sha256") != trial_sha256:
        return None
    return data


def run_longterm(
    cfg: Config,
    rooms: Sequence[str],
    levels: Sequence[str],
    trials: int,
    work_dir: Path,
    *,
    methods: Sequence[str] = METHODS,
    workers: int = 2,
    seed: int = 0,
    budget_minutes: float | None = None,
    scan: ScanOptions | None = None,
    localisation: str = "oracle",
    progress: Progress = lambda m: None,
) -> dict[str, Any]:
    """Every (trial, method) episode that the budget allows; returns the logs and run facts."""
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise LongtermError(f"unknown methods {bad} (known: {', '.join(METHODS)})")
    if localisation not in LOCALISATION:
        raise LongtermError(f"--localisation: one of {', '.join(LOCALISATION)}")
    if workers < 1:
        raise LongtermError(f"--workers must be >= 1, got {workers}")
    scan = scan or ScanOptions()
    paths = Paths(Path(work_dir))
    t_start = time.monotonic()
    deadline = None if budget_minutes is None else t_start + 60.0 * budget_minutes
    cfg_d, scan_d = cfg.to_dict(), asdict(scan)
    keys = trial_keys(rooms, levels, trials, seed)
    logs: list[dict[str, Any]] = []
    reused = 0
    todo: list[tuple[TrialKey, str]] = []
    for key in keys:
        # a log counts only for the current draw of its trial (no trial file yet: none)
        trial = paths.trial(key)
        digest = trial_digest(trial / "trial.json") if current_trial(trial) else None
        for m in methods:
            got = read_log(paths.log(key, m), digest) if digest is not None else None
            if got is not None:
                logs.append(got)
                reused += 1
            else:
                todo.append((key, m))
    progress(
        f"{len(keys)} trials x {len(methods)} methods: {reused} logs reused, {len(todo)} to run"
    )

    def out_of_time() -> bool:
        return deadline is not None and time.monotonic() >= deadline

    skipped = 0
    skipped_no_trial = 0
    rooms_info: list[dict[str, Any]] = []
    failed_rooms: dict[str, str] = {}
    # preparation jobs: (room, k) = the room's scan + map (k = 0) and its trials with index k;
    # they run in that order, and an episode starts as soon as its (room, k) is ready
    prep = [(k, r) for k in range(trials) for r in sorted({q[0].room for q in todo})]
    prep = [(k, r) for k, r in prep if any(q[0].room == r and q[0].index >= k for q in todo)]
    ready: set[tuple[str, int]] = set()
    busy_rooms: set[str] = set()
    queue = list(todo)
    ctx = get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=single_thread_worker) as pool:
        preps: dict[Future[dict[str, Any]], tuple[int, str]] = {}
        running: dict[Future[dict[str, Any]], tuple[TrialKey, str]] = {}
        while True:
            # fill free workers: episodes first, then the next preparation step of a room
            while len(running) + len(preps) < workers and not out_of_time():
                nxt = next((q for q in queue if (q[0].room, q[0].index) in ready), None)
                if nxt is not None:
                    queue.remove(nxt)
                    key, m = nxt
                    fut = pool.submit(
                        _episode_job, str(paths.work), key.id, m, cfg_d, scan_d, localisation
                    )
                    running[fut] = nxt
                    continue
                step = next(
                    (
                        (k, r)
                        for k, r in prep
                        if r not in busy_rooms
                        and r not in failed_rooms
                        and (k == 0 or (r, k - 1) in ready)
                    ),
                    None,
                )
                if step is None:
                    break
                prep.remove(step)
                k, r = step
                busy_rooms.add(r)
                fut = pool.submit(
                    _room_job, str(paths.work), r, seed, list(levels), k + 1, cfg_d, scan_d
                )
                preps[fut] = step
            if out_of_time() and (queue or prep):
                if queue:
                    progress(f"budget reached: {len(queue)} episodes not started")
                skipped += len(queue)
                queue.clear()
                prep.clear()
            if not preps and not running:
                if queue:  # their rooms failed
                    skipped += len(queue)
                    queue.clear()
                break
            done, _ = wait([*preps, *running], return_when=FIRST_COMPLETED, timeout=30)
            for fut in done:
                if fut in preps:
                    k, r = preps.pop(fut)
                    busy_rooms.discard(r)
                    try:
                        info = fut.result()
                    except Exception as exc:
                        failed_rooms[r] = f"{type(exc).__name__}: {exc}"
                        progress(f"room {r} failed: {failed_rooms[r]}")
                        skipped += sum(1 for q in queue if q[0].room == r)
                        queue = [q for q in queue if q[0].room != r]
                        continue
                    rooms_info.append({**info, "trial_index": k})
                    ready.add((r, k))
                    progress(f"room {r} trials {k} ready: {info}")
                    gone = [q for q in queue if q[0].id in info["missing_trials"]]
                    skipped_no_trial += len(gone)
                    queue = [q for q in queue if q[0].id not in info["missing_trials"]]
                    continue
                key, m = running.pop(fut)
                try:
                    log = fut.result()
                except Exception as exc:  # the worker process itself died
                    log = {**failed_log(key, m), "error": f"worker: {exc}"}
                logs.append(log)
                progress(
                    f"{key.id} {m}: long-term {log['longterm']}, skills {log['skills']}"
                    + (f", error {log['error'][:120]}" if "error" in log else "")
                    + (f" ({log.get('wall_s')} s)" if "wall_s" in log else "")
                )
    return {
        "logs": logs,
        "rooms_info": rooms_info,
        "failed_rooms": failed_rooms,
        "episodes": {
            "planned": len(keys) * len(methods),
            "reused": reused,
            "ran": len(logs) - reused,
            "not_started": skipped,
            "no_trial_drawn": skipped_no_trial,
            "errors": sum(1 for g in logs if "error" in g),
        },
        "wall_s": round(time.monotonic() - t_start, 1),
    }


__all__ = ["failed_log", "read_log", "run_longterm"]
