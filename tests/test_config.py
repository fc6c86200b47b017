from __future__ import annotations

import pytest

from dovsg.config import Config
from dovsg.errors import ConfigError


def test_defaults_carry_paper_and_release_values():
    cfg = Config()
    assert cfg.voxel.size_m == 0.01
    assert (cfg.mapping.w_geometric, cfg.mapping.w_visual, cfg.mapping.w_text) == (0.5, 0.4, 0.1)
    assert cfg.mapping.sim_threshold == 0.75
    assert cfg.reloc.icp_voxel_sizes_m == [0.04, 0.02, 0.01]
    assert cfg.change.delta_z_m == 0.02
    assert "handle" in cfg.classes.parts and "drawer" in cfg.classes.containers


def test_every_parameter_has_a_source():
    rows = Config().describe()
    assert len(rows) > 80
    missing = [r["key"] for r in rows if not r["source"]]
    assert missing == []


def test_instances_do_not_share_lists():
    a, b = Config(), Config()
    a.classes.parts.append("lid")
    assert "lid" not in b.classes.parts


def test_load_yaml_and_toml(tmp_path):
    (tmp_path / "c.yaml").write_text("mapping:\n  sim_threshold: 0.7\nvoxel:\n  size_m: 0.02\n")
    cfg = Config.load(tmp_path / "c.yaml")
    assert cfg.mapping.sim_threshold == 0.7 and cfg.voxel.size_m == 0.02
    (tmp_path / "c.toml").write_text('[planner]\nbackend = "openai"\nmax_retries = 5\n')
    cfg = Config.load(tmp_path / "c.toml")
    assert cfg.planner.backend == "openai" and cfg.planner.max_retries == 5


def test_overrides_convert_strings():
    cfg = Config().apply_overrides(
        ["reloc.icp_iterations=[10, 5]", "scan.keyframe_stride=2", "graph.inside_ratio=0.9"]
    )
    assert cfg.reloc.icp_iterations == [10, 5]
    assert cfg.scan.keyframe_stride == 2
    assert cfg.graph.inside_ratio == 0.9


@pytest.mark.parametrize(
    "override, message",
    [
        ("mapping.nope=1", "unknown key 'mapping.nope'"),
        ("nosection.x=1", "unknown config section"),
        ("scan.keyframe_stride=2.5", "cannot use"),
        ("mapping.sim_threshold=high", "cannot use"),
        ("novalue", "section.key=value"),
    ],
)
def test_bad_overrides(override, message):
    with pytest.raises(ConfigError, match=message):
        Config().apply_overrides([override])


def test_bad_config_files(tmp_path):
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read"):
        Config.load(tmp_path / "missing.yaml")
    (tmp_path / "bad.toml").write_text("[planner\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid toml"):
        Config.load(tmp_path / "bad.toml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        Config.load(tmp_path / "list.yaml")


def test_round_trip_dict():
    cfg = Config().apply_overrides(["navigation.cell_m=0.1"])
    again = Config.from_dict(cfg.to_dict())
    assert again == cfg
