"""``dovsg models check|download`` and ``dovsg bench perception`` (tiny models, offline)."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from dovsg.cli import main
from tests.io.makers import write_7scenes
from tests.perception.hf_fixtures import tiny_models  # noqa: F401

# Hub ids that do not exist: where the tests run with internet, nothing gets downloaded.
MISSING = [
    "--set", "perception.detector_model=dovsg-test/no-such-detector",
    "--set", "perception.encoder_model=dovsg-test/no-such-encoder",
    "--set", "perception.segmenter_model=dovsg-test/no-such-segmenter",
]  # fmt: skip


def run(capsys, *argv):  # type: ignore[no-untyped-def]
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def write_config(path: Path, models: dict[str, Path]) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "perception": {
                    "detector": "owlv2",
                    "detector_model": str(models["owlv2"]),
                    "segmenter": "sam2",
                    "segmenter_model": str(models["sam2"]),
                    "encoder": "siglip",
                    "encoder_model": str(models["siglip"]),
                    "device": "cpu",
                }
            }
        )
    )
    return path


def test_models_check_loads_local_folders(capsys, tmp_path, tiny_models) -> None:  # noqa: F811
    cfg = write_config(tmp_path / "cfg.yaml", tiny_models)
    rc, out, err = run(capsys, "models", "check", "--config", str(cfg), "--json")
    assert rc == 0, err
    doc = json.loads(out)
    rows = {r["stage"]: r for r in doc["stages"]}
    assert set(rows) == {"encoder", "detector", "segmenter", "tagger"}
    assert rows["detector"]["backend"] == "owlv2" and rows["detector"]["kind"] == "folder"
    assert all(r["loads"] and r["device"] == "cpu" and r["half"] is False for r in rows.values())
    assert rows["segmenter"]["present"] and rows["segmenter"]["path"] == str(tiny_models["sam2"])
    assert rows["tagger"]["kind"] == "encoder"


def test_models_check_reports_what_does_not_load(capsys, tmp_path) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump({"perception": {"segmenter_model": str(tmp_path / "nope")}}))
    rc, out, err = run(capsys, "models", "check", "--config", str(cfg), "--no-load", "--json")
    assert rc == 0
    rows = {r["stage"]: r for r in json.loads(out)["stages"]}
    assert rows["detector"]["model"] == "IDEA-Research/grounding-dino-tiny"
    assert rows["detector"]["kind"] == "hub" and "loads" not in rows["detector"]
    assert rows["segmenter"]["kind"] == "folder" and rows["segmenter"]["present"] is False
    rc, out, err = run(capsys, *MISSING, "--set", f"perception.segmenter_model={tmp_path / 'nope'}",
                       "models", "check", "--json")  # fmt: skip
    assert rc == 1 and "Traceback" not in err
    rows = {r["stage"]: r for r in json.loads(out)["stages"]}
    assert rows["segmenter"]["loads"] is False
    assert "folder does not exist" in rows["segmenter"]["error"]
    assert rows["encoder"]["loads"] is False and "no-such-encoder" in rows["encoder"]["error"]
    assert rows["detector"]["loads"] is False and "cannot load" in rows["detector"]["error"]
    assert "needs the encoder" in rows["tagger"]["error"]
    rc, out, err = run(capsys, "--set", "perception.detector=yolo", "models", "check")
    assert rc == 2 and "unknown back end 'yolo'" in err


def test_models_download_fails_clearly_offline(capsys, tmp_path) -> None:
    target = tmp_path / "weights"
    rc, out, err = run(capsys, *MISSING, "models", "download", "detector", "--to", str(target))
    assert rc == 2 and out == "" and "Traceback" not in err
    assert "cannot download 'dovsg-test/no-such-detector'" in err
    assert "perception.detector_model=DIR" in err
    assert not target.exists()  # nothing half-made left behind
    rc, _, err = run(capsys, "models", "download", str(tmp_path), "--to", str(target))
    assert rc == 2 and "local folder already" in err


def test_bench_perception_tiny(capsys, tmp_path, synthetic, tiny_models) -> None:  # noqa: F811
    scan = write_7scenes(tmp_path / "scan", synthetic[0])
    out_json = tmp_path / "perception.json"
    rc, _, err = run(
        capsys, "--set", "perception.device=cpu", "bench", "perception", "--json", str(out_json),
        "--images", "1", "--models", "tiny", "--frames", str(scan), "--threads", "1",
    )  # fmt: skip
    assert rc == 0, err
    doc = json.loads(out_json.read_text())
    assert doc["device"] == "cpu" and doc["weights"] == "tiny-random"
    assert doc["torch_threads"] == 1
    stages = doc["seconds_per_image"]
    assert set(stages) == {"tag", "detect", "segment", "postprocess", "encode", "total"}
    assert all(v >= 0 for v in stages.values()) and stages["total"] > 0
    assert doc["images"] == 1 and doc["image_size"] == [48, 64]
    assert {"machine", "config"} <= set(doc)
    assert "seconds per image" in out_json.with_suffix(".md").read_text()
    rc, _, err = run(
        capsys, *MISSING, "bench", "perception", "--json", str(out_json), "--models", "configured",
        "--frames", str(scan),
    )  # fmt: skip
    assert rc == 2 and "cannot load" in err


def test_dovsg_map_with_tiny_transformers_models(capsys, tmp_path, synthetic, tiny_models) -> None:  # noqa: F811
    scan = write_7scenes(tmp_path / "scan", synthetic[0])
    cfg = write_config(tmp_path / "cfg.yaml", tiny_models)
    rc, out, err = run(
        capsys, "--config", str(cfg),
        "--set", "perception.tagger_min_probability=0", "--set", "perception.box_threshold=0",
        "--set", "perception.min_score=0", "--set", "mapping.min_detections=1",
        "map", str(scan), "--out", str(tmp_path / "memory"), "--perception", "transformers",
        "--frames", "0:6:1", "--floor", "never", "--json",
    )  # fmt: skip
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["perception"] == "transformers" and summary["frames"] == 6
    assert summary["detections"] > 0  # random tiny models at threshold 0 still detect
    assert (tmp_path / "memory").is_dir() and any((tmp_path / "memory").iterdir())
