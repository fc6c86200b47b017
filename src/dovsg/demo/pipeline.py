"""The main job behind ``make demo``: the embedded default, end to end, with no downloads.

Stages (each timed in the run record and shown as it runs):
  1. scan: generate and scan a simulated room (PyBullet, procedural textures, noisy depth);
  2. memory: map it with the oracle perception back end (realism noise on) and store version 1
     (objects, scene graph, keyframes, relocalisation index), scored against the ground truth;
  3. changes: a long-term scenario (a two-task instruction; before task 1 the object of task 2
     is moved far away and a second object near task 1 is nudged, both observable during
     task 1);
  4. tasks: the executor runs the instruction on the simulated robot with memory updates after
     each step (the robot entry point, :mod:`dovsg.demo.execute`); when it cannot run, the robot's
     task-1 observations are fed to the memory update directly and the report says why;
  5. the change detection scored against what the simulator applied;
  6. pictures (top view with the robot's path and the changes, scene graph before and after),
     a rerun recording, and ``report.json`` / ``report.md``.
A stage that fails after the memory exists is recorded in the report (``failures``) and the
job goes on; only errors before that (or in writing the report) are fatal.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from dovsg.config import Config
from dovsg.demo.outputs import markdown_summary, pictures, recording
from dovsg.demo.scoring import (
    applied_row,
    by_robot,
    gt_labels,
    map_quality,
    name_map_parents,
    name_parents,
    observed_folders,
    picked,
    score_changes,
    version_row,
)
from dovsg.errors import DovsgError
from dovsg.fsutil import atomic_write_json
from dovsg.runs import RunRecorder, machine_info

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoOptions:
    room: str = "kitchen"
    seed: int = 0
    frames: int = 60
    width: int = 320
    height: int = 240
    keyframe_stride: int | None = None  # None: scan.keyframe_stride
    second_change: str = "minor"
    trial_draws: int = 4  # plain draws, see dovsg.demo.scenario.TRIAL_DRAWS
    # the long-term benchmark's executable draw (with its start pose); plain draws only when
    # it finds none
    executable_trial: bool = True
    # which executable trial of the seed (sim.trials: trial k of the seed). The default shows
    # the whole loop: kitchen seed 0's trial 0 fails task 2's pick (the cup moved next to the
    # cabinet's door: no grasp reaches it past the door), trial 1 completes both tasks
    trial: int = 1
    execute: bool = True  # False: skip the executor, observe task 1's stops directly
    recording: bool = True
    # the robot's observation images when the config leaves them at the description's size
    # (ours: 320 x 240 makes each memory update about 4x cheaper, see api-exec.md)
    observation_size: tuple[int, int] = (320, 240)


class StageListener(Protocol):
    def begin(self, index: int, total: int, text: str) -> None: ...

    def end(self, index: int, total: int, text: str, seconds: float, ok: bool) -> None: ...


class LogListener:
    """Stage progress as log lines (the CLI shows a rich progress display instead)."""

    def begin(self, index: int, total: int, text: str) -> None:
        log.info("%d/%d %s", index, total, text)

    def end(self, index: int, total: int, text: str, seconds: float, ok: bool) -> None:
        log.info("%d/%d %s: %s in %.1f s", index, total, text, "done" if ok else "FAILED", seconds)


STAGES = ("scan", "memory", "scenario", "tasks", "changes", "pictures", "recording", "report")


@dataclass
class Stages:
    rec: RunRecorder
    listener: StageListener
    failures: list[dict[str, Any]] = field(default_factory=list)
    _index: int = 0

    @contextmanager
    def run(self, name: str, text: str, *, fatal: bool) -> Iterator[None]:
        """Time the stage; a non-fatal failure is recorded and swallowed."""
        self._index += 1
        self.listener.begin(self._index, len(STAGES), text)
        t0 = time.perf_counter()
        ok = False
        try:
            with self.rec.stage(name):
                yield
            ok = True
        except Exception as exc:
            if fatal or not isinstance(exc, (DovsgError, RuntimeError, ValueError, OSError)):
                raise
            log.warning("%s failed: %s", name, exc)
            self.failures.append({"stage": name, "message": f"{type(exc).__name__}: {exc}"})
        finally:
            self.listener.end(self._index, len(STAGES), text, time.perf_counter() - t0, ok)


def run_demo(
    config: Config,
    runs_dir: Path,
    options: DemoOptions | None = None,
    listener: StageListener | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Run every stage; returns the run folder and the report document."""
    from dovsg.change.bootstrap import init_memory
    from dovsg.demo.execute import Execution, observe_task1
    from dovsg.demo.scenario import Scenario, make_scenario
    from dovsg.io import open_dataset
    from dovsg.memory import MemoryStore
    from dovsg.report import detected_changes, overall_status, task_outcomes, write_report
    from dovsg.sim.scan import scan_room

    opt = options or DemoOptions()
    cfg = demo_config(config, opt)
    rec = RunRecorder("demo", cfg, runs_dir=runs_dir)
    stages = Stages(rec, listener or LogListener())
    sim_dir, mem_dir = rec.path / "sim", rec.path / "memory"
    doc: dict[str, Any] = {
        "schema": "dovsg.run_report",
        "version": 1,
        "run_id": rec.run_id,
        "room": opt.room,
        "seed": opt.seed,
        "tasks": [],
        "changes": {"applied": [], "detected": [], "score": None},
        "memory": {"path": str(mem_dir), "versions": []},
        "pictures": {},
        "recording": None,
    }
    try:
        with stages.run(
            "scan", f"scanning a simulated {opt.room} ({opt.frames} frames)", fatal=True
        ):
            scan_room(
                opt.room,
                opt.seed,
                sim_dir,
                cfg,
                frames=opt.frames,
                width=opt.width,
                height=opt.height,
            )
            reader = open_dataset(sim_dir)
        with stages.run("memory", "mapping, scene graph, memory version 1", fatal=True):
            stride = opt.keyframe_stride or cfg.scan.keyframe_stride
            indices = list(range(0, len(reader), stride))
            _, mapping = init_memory(reader, mem_dir, cfg, "oracle", indices)
            doc["mapping"] = {k: v for k, v in mapping.items() if k != "seconds"}
            doc["quality"] = map_quality(reader, indices, MemoryStore(mem_dir), cfg)
    except Exception as exc:
        rec.finish(status="failed", extra={"error": f"{type(exc).__name__}: {exc}"})
        raise

    scenario: Scenario | None = None
    with stages.run("scenario", "scene changes before task 1 (positional + second)", fatal=False):
        labels = {o.label for o in MemoryStore(mem_dir).load(1, keyframes=False).objects}
        scenario = make_scenario(
            sim_dir,
            cfg,
            opt.seed,
            rec.path / "change",
            opt.second_change,
            labels,
            opt.trial_draws,
            memory=mem_dir if opt.executable_trial else None,
            trial_index=opt.trial,
        )
        doc["instruction"] = scenario.trial["instruction"]
        doc["scenario"] = {
            "trial": str(scenario.trial_dir.relative_to(rec.path)),
            **scenario.choice,
        }
        doc["changes"]["applied"] = name_parents(
            [applied_row(e) for e in scenario.applied], gt_labels(sim_dir, scenario)
        )

    execution = Execution(mode="none", note="no scenario to execute")
    with stages.run("tasks", "executing the two tasks with memory updates", fatal=False):
        if scenario is None:
            raise DovsgError("nothing to execute: the scene changes could not be made")
        execution = _execute(scenario, mem_dir, rec.path, cfg, opt)
        if execution.mode == "scripted":
            execution = observe_task1(scenario, mem_dir, cfg, execution.note)
        elif MemoryStore(mem_dir).latest() == 1:
            # the executor stopped before any update: still show the change detection
            why = execution.error or "the executor stopped before its first observation"
            seen = observe_task1(scenario, mem_dir, cfg, why)
            execution.stops_xy = execution.stops_xy or seen.stops_xy
            execution.note += "; " + seen.note
    doc["execution"] = execution.summary()
    if execution.episode is not None:  # every attempt with its reason and memory update
        atomic_write_json(rec.path / "episode.json", execution.episode)
        doc["execution"]["episode"] = "episode.json"
    if scenario is not None:
        doc["tasks"] = task_outcomes(
            scenario.trial["tasks"],
            scenario.trial["plan"]["subtasks"],
            execution.episode,
            execution.verdicts,
        )

    store = MemoryStore(mem_dir)
    history = store.history()
    reports = [h.report if h.version > 1 else None for h in history]
    doc["memory"]["versions"] = [version_row(h) for h in history]
    doc["changes"]["detected"] = name_map_parents(detected_changes(reports), store)
    own = picked(execution.episode)  # the robot's own doing is no scene change
    for row in doc["changes"]["detected"]:
        if by_robot(own, row["object"], row["version"]):
            row["by_robot"] = True
    with stages.run("changes", "scoring the detected changes against the applied", fatal=False):
        if scenario is not None and len(history) > 1:
            folders = observed_folders(rec.path / "robot")
            if any(str(scenario.observations) in h.message for h in history):
                folders += [p for p in sorted(scenario.observations.iterdir()) if p.is_dir()]
            doc["changes"]["score"] = score_changes(
                reader, indices, scenario, folders, store, [r for r in reports if r], cfg, own
            )
    changed = {d["object"] for d in doc["changes"]["detected"]}
    with stages.run("pictures", "pictures: top view, changes, scene graphs", fatal=False):
        doc["pictures"] = pictures(rec.path, store, scenario, execution, changed, cfg)
    with stages.run("recording", "rerun recording (.rrd)", fatal=False):
        if opt.recording:
            doc["recording"] = recording(rec.path, store, execution, scenario, reports).name
    doc["failures"] = list(stages.failures) + execution.failures()
    doc["status"] = overall_status(doc["tasks"], doc["failures"])
    doc["summary"] = markdown_summary(doc)
    with stages.run("report", "writing report.json and report.md", fatal=True):
        doc["timings_s"] = {k: round(v, 2) for k, v in rec.timings.items()}
        doc["machine"] = machine_info()
        write_report(rec.path, doc)
    rec.finish(status=doc["status"], extra={"report": "report.md"})
    return rec.path, doc


def demo_config(config: Config, opt: DemoOptions) -> Config:
    """``config`` with the demo's observation size where the config leaves it open."""
    rc = config.robot
    if rc.observation_width or rc.observation_height:
        return config
    cfg = Config.from_dict(config.to_dict())
    cfg.robot.observation_width, cfg.robot.observation_height = opt.observation_size
    return cfg


def _execute(scenario: Any, mem_dir: Path, run: Path, cfg: Config, opt: DemoOptions) -> Any:
    from dovsg.demo.execute import Execution, execute_instruction

    if not opt.execute:
        return Execution(mode="scripted", note="the executor was switched off (--no-execute)")
    return execute_instruction(scenario, mem_dir, run / "robot", cfg, opt.seed)
