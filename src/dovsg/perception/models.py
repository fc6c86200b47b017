"""What ``dovsg models check|download`` and ``dovsg bench perception`` do, without the CLI.

``check_models`` reports, per stage, the configured back end, where its weights are (a local
folder, the hub cache, or nowhere yet), whether it loads and on which device.
``download_model`` fetches a hub snapshot into a folder the config can then name.
``bench_perception`` times each stage per image on real frames.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config, PerceptionConfig
from dovsg.errors import DovsgError

STAGE_MODELS = {
    "detector": "detector_model",
    "segmenter": "segmenter_model",
    "encoder": "encoder_model",
    "tagger": "tagger_model",
}
RAM_PLUS_REPO = "xinyu1205/recognize-anything-plus-model"


def weights_location(name: str) -> dict[str, Any]:
    """Where a hub id or folder's files are now, without touching the network."""
    from dovsg.perception.hf.common import is_local

    if not name:
        return {"kind": "none", "path": None, "present": False}
    if is_local(name):
        path = Path(name).expanduser()
        return {"kind": "folder", "path": str(path), "present": (path / "config.json").is_file()}
    try:
        from huggingface_hub import try_to_load_from_cache

        cached = try_to_load_from_cache(name, "config.json")
    except Exception:  # a malformed repo id: reported as absent, the load step says why
        cached = None
    if isinstance(cached, str):
        return {"kind": "hub", "path": str(Path(cached).parent), "present": True}
    return {"kind": "hub", "path": None, "present": False}


def _stage_row(stage: str, backend: str, model: str) -> dict[str, Any]:
    return {"stage": stage, "backend": backend, "model": model, **weights_location(model)}


def check_models(cfg: PerceptionConfig, *, load: bool = True) -> list[dict[str, Any]]:
    """Per stage: back end, model, weights location, and ``loads`` + ``device`` or ``error``."""
    from dovsg.perception.registry import Stages, check_names

    check_names(cfg)
    rows = [
        _stage_row("encoder", cfg.encoder, cfg.encoder_model),
        _stage_row("detector", cfg.detector, cfg.detector_model),
        _stage_row("segmenter", cfg.segmenter, cfg.segmenter_model),
        _stage_row("tagger", cfg.tagger, cfg.tagger_model if cfg.tagger == "ram" else ""),
    ]
    if cfg.tagger == "zeroshot":
        rows[3].update(kind="encoder", path=None, present=rows[0]["present"])
    if not load:
        return rows
    stages = Stages(cfg)
    try:
        placement = stages.placement()
    except DovsgError as exc:
        for row in rows:
            row.update(loads=False, error=str(exc))
        return rows
    encoder = None
    for row in rows:
        start = time.perf_counter()
        try:
            if row["stage"] == "encoder":
                encoder = stages.encoder(placement)
            elif row["stage"] == "detector":
                stages.detector(placement)
            elif row["stage"] == "segmenter":
                stages.segmenter(placement)
            else:
                if encoder is None and cfg.tagger == "zeroshot":
                    raise DovsgError("needs the encoder, which did not load")
                stages.tagger(encoder, placement)  # type: ignore[arg-type]
            row.update(loads=True, device=placement.device, half=placement.half)
        except DovsgError as exc:
            row.update(loads=False, error=str(exc))
        row["load_s"] = round(time.perf_counter() - start, 3)
    return rows


def download_model(name: str, to: str | Path, cfg: PerceptionConfig) -> Path:
    """Snapshot a hub repository (or the one a stage is configured with) into ``to``."""
    from dovsg.perception.hf.common import is_local

    repo = getattr(cfg, STAGE_MODELS[name]) if name in STAGE_MODELS else name
    if name == "tagger" and not repo:
        repo = RAM_PLUS_REPO if cfg.tagger == "ram" else ""
    if not repo:
        raise DovsgError(f"{name}: nothing to download (tagger {cfg.tagger!r} uses the encoder)")
    if is_local(repo):
        raise DovsgError(f"{repo}: is a local folder already; nothing to download")
    try:
        from huggingface_hub import snapshot_download
    except ImportError:
        raise DovsgError(
            "downloading needs huggingface_hub (pip install 'dovsg[models]')"
        ) from None
    target = Path(to).expanduser()
    created = not target.exists()
    try:
        target.mkdir(parents=True, exist_ok=True)
        path = snapshot_download(repo_id=repo, local_dir=str(target), etag_timeout=10)
    except Exception as exc:  # offline, unknown repo, gated repo, disk full: one message
        if created and target.is_dir() and not any(target.iterdir()):
            target.rmdir()  # leave nothing behind that looks like a download
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0].rstrip(".")
        key = STAGE_MODELS.get(name, "{detector,segmenter,encoder}_model")
        raise DovsgError(
            f"cannot download {repo!r} into {target}: {first}. This needs internet access to "
            f"huggingface.co; without it here, run `dovsg models download {name} --to DIR` on "
            f"a machine that has it, copy DIR here and set perception.{key}=DIR"
        ) from None
    return Path(path)


# ---- benchmark ----------------------------------------------------------------------------
def default_frames_dir() -> Path | None:
    """The shared 7-Scenes kitchen beside the checkout, when present."""
    import dovsg

    root = Path(dovsg.__file__).resolve().parents[2]
    path = root.parent / "shared" / "data" / "7scenes-redkitchen"
    return path if (path / "camera-intrinsics.txt").is_file() else None


def bench_images(n: int, source: str | Path | None = None) -> tuple[list[Any], str]:
    """``n`` RGB images spread over a scan (``source``, else the shared kitchen, else the
    synthetic room at 640x480) and a description of where they came from."""
    folder = Path(source) if source else default_frames_dir()
    if folder is not None:
        from dovsg.io import open_dataset

        reader = open_dataset(folder)
        picks = np.linspace(0, len(reader) - 1, max(n, 1)).round().astype(int)
        return [reader.frame(int(i)).rgb for i in picks], str(folder)
    from dovsg.fixtures import synthetic_scan

    frames, _ = synthetic_scan(n_frames=max(n, 1), width=640, height=480)
    return [f.rgb for f in frames], "synthetic room 640x480"


def tiny_config(cfg: Config, folder: Path, *, full: bool = False) -> Config:
    """``cfg`` with every model replaced by a random-weight one written into ``folder``
    (tiny, or ``full``-size architectures)."""
    from dovsg.perception.taggers import read_vocabulary
    from dovsg.perception.tiny import build_tiny

    p = cfg.perception
    vocabulary = read_vocabulary(p.tagger_vocabulary or None) + list(p.tagger_classes)
    for stage, family in (
        ("detector", p.detector),
        ("segmenter", p.segmenter),
        ("encoder", p.encoder),
    ):
        out = build_tiny(family, folder / family, vocabulary=vocabulary, full=full)
        setattr(p, STAGE_MODELS[stage], str(out))
    if p.tagger == "ram":
        p.tagger = "zeroshot"
    # random weights score near chance: let the boxes through so every stage does work
    p.tagger_min_probability = 0.0
    p.box_threshold = p.text_threshold = p.min_score = 0.0
    return cfg


def bench_perception(
    cfg: Config,
    *,
    images: int = 5,
    models: str = "auto",
    source: str | Path | None = None,
    threads: int = 0,
) -> dict[str, Any]:
    """Seconds per image per stage (one warm-up image excluded) and the models used.

    ``threads`` > 0 sets torch's CPU thread count for the run (0: torch's default).
    """
    import torch

    previous_threads = torch.get_num_threads()
    if threads > 0:
        torch.set_num_threads(threads)
    try:
        return _bench(cfg, images, models, source) | {"torch_threads": torch.get_num_threads()}
    finally:
        torch.set_num_threads(previous_threads)


def _bench(cfg: Config, images: int, models: str, source: str | Path | None) -> dict[str, Any]:
    from dovsg.perception.registry import build_pipeline

    if models not in {"auto", "configured", "tiny", "full-random"}:
        raise DovsgError(f"--models must be auto, configured, tiny or full-random, not {models!r}")
    imgs, origin = bench_images(images + 1, source)
    with tempfile.TemporaryDirectory(prefix="dovsg-tiny-") as tmp:
        weights = "configured"
        load_error = None
        start = time.perf_counter()
        try:
            if models in {"tiny", "full-random"}:
                raise DovsgError(f"{models} models requested")
            pipeline = build_pipeline(cfg)
        except DovsgError as exc:
            if models == "configured":
                raise
            load_error = None if models in {"tiny", "full-random"} else str(exc)
            weights = "full-size-random" if models == "full-random" else "tiny-random"
            cfg = tiny_config(cfg, Path(tmp), full=models == "full-random")
            start = time.perf_counter()
            pipeline = build_pipeline(cfg)
        load_s = time.perf_counter() - start
        pipeline(imgs[0])  # warm-up: first-call allocations and the tagger's text features
        pipeline.times = type(pipeline.times)()
        counts = [len(pipeline(img)) for img in imgs[1:]]
        per_image = pipeline.times.per_image()
    p = cfg.perception
    return {
        "device": pipeline.device,
        "seconds_per_image": per_image,
        "weights": weights,
        "configured_load_error": load_error,
        "models": {
            "tagger": p.tagger,
            "detector": f"{p.detector}: {p.detector_model}"
            if weights == "configured"
            else p.detector,
            "segmenter": f"{p.segmenter}: {p.segmenter_model}"
            if weights == "configured"
            else p.segmenter,
            "encoder": f"{p.encoder}: {p.encoder_model}" if weights == "configured" else p.encoder,
        },
        "images": len(imgs) - 1,
        "image_size": list(imgs[0].shape[:2]),
        "image_source": origin,
        "detections_per_image": float(np.mean(counts)) if counts else 0.0,
        "load_seconds": load_s,
    }
