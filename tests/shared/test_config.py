"""Deployment config: one YAML, environment overrides, one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from iros.shared.config import ConfigError, load_config

pytestmark = pytest.mark.unit

REPO = Path(__file__).resolve().parents[2]


def test_defaults_carry_the_papers_thresholds() -> None:
    config = load_config(env={})
    assert config.perception.kfc_threshold == 0.45
    assert config.matcher.arrival_threshold == 0.8
    assert config.reasoner.token_budget == 150
    assert config.reasoner.suppress_from == 0.8
    assert config.zenoh.multicast_scouting is False


def test_yaml_file_and_environment_override(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text("robot_id: r2\nmatcher:\n  threshold: 0.7\nzenoh:\n  connect: [tcp/10.0.0.2:7447]\n")
    config = load_config(path, env={"IROS__MATCHER__THRESHOLD": "0.5", "IROS__EXECUTOR__DEADMAN_S": "2"})
    assert config.robot_id == "r2"
    assert config.matcher.threshold == 0.5  # the environment wins over the file
    assert config.executor.deadman_s == 2.0
    assert config.zenoh.connect == ["tcp/10.0.0.2:7447"]


def test_environment_list_override_is_parsed_as_yaml() -> None:
    config = load_config(env={"IROS__ZENOH__CONNECT": "[tcp/127.0.0.1:9000, tcp/127.0.0.1:9001]"})
    assert config.zenoh.connect == ["tcp/127.0.0.1:9000", "tcp/127.0.0.1:9001"]


def test_out_of_range_value_names_field_value_and_limit(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("matcher:\n  threshold: 1.5\n")
    with pytest.raises(ConfigError) as info:
        load_config(path, env={})
    message = str(info.value)
    assert "\n" not in message
    assert "matcher.threshold" in message and "1.5" in message and "less than or equal to 1" in message


def test_a_descriptor_size_off_its_grid_says_what_to_pick() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(env={"IROS__PERCEPTION__DESCRIPTOR_SIZE": "100"})
    message = str(info.value)
    assert "\n" not in message
    assert "descriptor_size 100 is not a multiple of descriptor_grid 14; pick a size like 112" in message


def test_environment_error_names_the_variable() -> None:
    with pytest.raises(ConfigError, match="IROS__REASONER__TOKEN_BUDGET") as info:
        load_config(env={"IROS__REASONER__TOKEN_BUDGET": "lots"})
    assert "reasoner.token_budget" in str(info.value)


def test_typo_lists_the_allowed_fields(tmp_path: Path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text("perception:\n  kfc_treshold: 0.3\n")
    with pytest.raises(
        ConfigError, match=r"unknown field perception\.kfc_treshold; allowed here: .*kfc_threshold"
    ):
        load_config(path, env={})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("robot_id: [a\n", "not valid YAML at line"),
        ("- just\n- a list\n", "top level must be a mapping"),
        ("robot_id: 'bad/id'\n", "robot_id"),
        ("up:\n  services: [teleporter]\n", "unknown services"),
    ],
)
def test_malformed_files_give_one_readable_line(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(path, env={})


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml", env={})


def test_cli_stops_with_one_line_and_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("executor:\n  stop_distance_m: -1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "iros.shared.cli", "--config", str(path), "config"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "executor.stop_distance_m" in lines[0] and "-1" in lines[0]


def test_shipped_configs_validate() -> None:
    configs = sorted((REPO / "configs").glob("*.yaml")) + sorted((REPO / "deploy").glob("**/*.yaml"))
    configs = [c for c in configs if "compose" not in c.name]
    assert configs, "no deployment configs shipped"
    for path in configs:
        load_config(path, env={})


def test_environment_scalars_keep_their_string_form_for_string_fields() -> None:
    config = load_config(env={"IROS__CAMERA__GOAL_ROOM": "306", "IROS__MATCHER__THRESHOLD": "0.55"})
    assert config.camera.goal_room == "306"
    assert config.matcher.threshold == 0.55
    assert load_config(env={"IROS__CAMERA__GOAL_ROOM": "null"}).camera.goal_room is None
