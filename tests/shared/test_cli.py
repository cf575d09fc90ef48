"""The `iros` command as an operator uses it: health, up, Ctrl-C."""

from __future__ import annotations

import json
import logging
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from iros.shared.config import LogSettings
from iros.shared.logs import setup_logging
from iros.shared.testing import Router, free_port, spawn

REPO = Path(__file__).resolve().parents[2]


def _iros(*args: str, config: Path, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iros.shared.cli", "--config", str(config), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.unit
def test_json_logs_carry_robot_service_and_seq(capsys: pytest.CaptureFixture[str]) -> None:
    logger = setup_logging("r7", "perception", LogSettings(format="json"))
    logger.info("key frame", extra={"seq": 42})
    logging.getLogger().handlers.clear()
    entry = json.loads(capsys.readouterr().err.strip().splitlines()[-1])
    assert entry["robot"] == "r7" and entry["service"] == "perception" and entry["seq"] == 42
    assert entry["msg"] == "key frame" and entry["level"] == "INFO"


@pytest.mark.integration
def test_health_lists_live_services_and_fails_for_a_missing_one(router: Router, tmp_path: Path) -> None:
    config = router.write_config(tmp_path / "c.yaml")
    peer = spawn(["-m", "tests.peers.echo_peer"], config_path=config, env={"PYTHONPATH": str(REPO)})
    try:
        router.wait_alive("echo", timeout=20.0)
        listed = _iros("health", config=config)
        assert listed.returncode == 0 and "echo: alive" in listed.stdout
        assert _iros("health", "--service", "echo", config=config).returncode == 0
        missing = _iros("health", "--service", "reasoner", config=config)
        assert missing.returncode == 1 and "reasoner: MISSING" in missing.stdout
    finally:
        peer.kill()
        peer.wait()


@pytest.mark.integration
def test_health_without_a_router_says_so_in_one_line(tmp_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(f"zenoh:\n  connect: [tcp/127.0.0.1:{free_port()}]\n  open_timeout_s: 1\n")
    proc = _iros("health", config=config)
    assert proc.returncode == 3
    assert "no Zenoh router" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.integration
def test_unknown_service_is_one_readable_line(tmp_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("robot_id: r\n")
    proc = _iros("service", "teleporter", config=config)
    assert proc.returncode != 0 and "no service 'teleporter' installed" in proc.stderr


@pytest.mark.integration
@pytest.mark.slow
def test_up_starts_router_and_services_health_lists_them_ctrl_c_stops_all(tmp_path: Path) -> None:
    port = free_port()
    services = ["camera", "executor"]
    config = tmp_path / "up.yaml"
    config.write_text(
        "robot_id: uptest\n"
        f"zenoh:\n  connect: [tcp/127.0.0.1:{port}]\n"
        f"up:\n  router_listen: tcp/127.0.0.1:{port}\n  services: [{', '.join(services)}]\n"
        "log:\n  format: text\n"
        "camera:\n  width: 160\n  height: 120\n"
    )
    log = tmp_path / "up.log"
    up = spawn(["-m", "iros.shared.cli", "--config", str(config), "up"], log_path=log)
    try:
        deadline = time.monotonic() + 60.0
        alive: set[str] = set()
        while time.monotonic() < deadline and not set(services) <= alive:
            proc = _iros("health", config=config)
            alive = {line.split(":")[0] for line in proc.stdout.splitlines() if line.endswith(": alive")}
            time.sleep(0.5)
        assert set(services) <= alive, log.read_text()[-3000:]
    finally:
        up.send_signal(signal.SIGINT)
        code = up.wait(20.0)
    text = log.read_text()
    assert code == 0, text[-3000:]
    assert "stopped: camera=0, executor=0" in text
    for name in services:
        assert f"[{name}" in text  # children's logs are streamed with a prefix
