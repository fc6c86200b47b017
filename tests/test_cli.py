from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dovsg.cli import main

from .io.makers import write_7scenes


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_info_json_is_one_document(capsys, synthetic, tmp_path):
    root = write_7scenes(tmp_path / "s", synthetic[0])
    rc, out, _ = run(capsys, "info", str(root), "--json")
    assert rc == 0
    doc = json.loads(out)
    assert doc["format"] == "7scenes"
    assert doc["frames"] == 6
    assert (doc["width"], doc["height"]) == (64, 48)
    assert doc["has_poses"] is True
    lo, hi = doc["depth_range_m"]
    assert 0.5 < lo < hi < 6.0


def test_info_bad_input_is_one_line_error(capsys, tmp_path):
    (tmp_path / "empty").mkdir()
    rc, out, err = run(capsys, "info", str(tmp_path / "empty"), "--json")
    assert rc == 2
    assert out == ""
    assert "empty folder" in err and "Traceback" not in err


@pytest.mark.shared_data
def test_info_redkitchen(capsys, redkitchen):
    rc, out, _ = run(capsys, "info", str(redkitchen), "--json")
    assert rc == 0
    doc = json.loads(out)
    assert doc["frames"] == 600
    assert (doc["width"], doc["height"]) == (640, 480)
    assert doc["intrinsics"]["fx"] == 585.0
    assert doc["has_poses"] is True


def test_config_overrides_reach_commands(capsys):
    rc, out, _ = run(capsys, "--set", "voxel.size_m=0.02", "config", "--json")
    assert rc == 0
    assert json.loads(out)["voxel"]["size_m"] == 0.02
    rc, _, err = run(capsys, "--set", "voxel.nope=1", "config")
    assert rc == 2 and "unknown key" in err


def test_config_sources_listing(capsys):
    _, out, _ = run(capsys, "config", "--json", "--sources")
    rows = json.loads(out)
    assert {"key", "value", "source", "doc"} <= set(rows[0])


@pytest.mark.parametrize("cmd", [[], ["info"], ["demo"], ["config"], ["bench"]])
def test_help_everywhere(cmd):
    proc = subprocess.run(
        [sys.executable, "-m", "dovsg", *cmd, "--help"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "Usage" in proc.stdout


def test_installed_console_script(synthetic, tmp_path):
    from pathlib import Path

    exe = Path(sys.executable).parent / "dovsg"
    if not exe.is_file():
        pytest.skip(f"no dovsg console script beside {sys.executable} (package not installed)")
    root = write_7scenes(tmp_path / "s", synthetic[0])
    proc = subprocess.run([str(exe), "info", str(root), "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["frames"] == 6
