"""Base drivers: the serial line protocol through a pty, the Twist CDR bytes, the bus drivers."""

from __future__ import annotations

import os
import struct
import threading
import time

import pytest
import serial

from iros.executor.drivers.ros2_twist import (
    CDR_LE_HEADER,
    TWIST_CDR_SIZE,
    Ros2TwistDriver,
    parse_twist_cdr,
    rmw_zenoh_attachment,
    twist_cdr,
)
from iros.executor.drivers.serial_motor import ProtocolError, SerialMotorDriver, format_command, parse_command
from iros.shared.messages import VelocityCommand
from iros.shared.testing import Router


def cmd(
    vx: float = 0.25, vy: float = 0.0, wz: float = -0.5, ttl: float = 0.3, seq: int = 0
) -> VelocityCommand:
    return VelocityCommand(seq=seq, stamp=1.0, vx=vx, vy=vy, wz=wz, ttl_s=ttl)


# --------------------------------------------------------------------------- serial


@pytest.mark.unit
def test_the_line_protocol_round_trips() -> None:
    line = format_command(cmd())
    assert line == b"V 0.2500 0.0000 -0.5000 300\n"
    assert parse_command(line) == ("V", (0.25, 0.0, -0.5, 300))
    assert parse_command(b"S\n") == ("S", None)


@pytest.mark.unit
@pytest.mark.parametrize(
    "bad", [b"V 1 2\n", b"X\n", b"V a b c 10\n", b"V nan 0 0 10\n", b"V 0 0 0 0\n", b"V 0 0 0 99999\n"]
)
def test_the_protocol_rejects_malformed_lines(bad: bytes) -> None:
    with pytest.raises(ProtocolError):
        parse_command(bad)


class MotorControllerEmulator(threading.Thread):
    """The firmware side of the protocol on a pty master: parse, record, answer OK/ERR."""

    def __init__(self, fd: int, answer: bool = True) -> None:
        super().__init__(daemon=True)
        self.fd = fd
        self.answer = answer
        self.received: list[tuple[str, tuple[float, float, float, int] | None]] = []
        self.errors = 0
        self.stop_event = threading.Event()

    def run(self) -> None:
        buffer = b""
        while not self.stop_event.is_set():
            try:
                chunk = os.read(self.fd, 256)
            except OSError:
                return
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                try:
                    self.received.append(parse_command(line))
                    reply = b"OK\n"
                except ProtocolError as exc:
                    self.errors += 1
                    reply = f"ERR {exc}\n".encode()
                if self.answer:
                    os.write(self.fd, reply)


def wait_for(predicate, timeout: float = 3.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


@pytest.mark.integration
def test_serial_driver_through_a_pty_pair() -> None:
    master, slave = os.openpty()
    firmware = MotorControllerEmulator(master)
    firmware.start()
    driver = SerialMotorDriver(os.ttyname(slave), baudrate=115200, max_unacked=3)
    try:
        for seq in range(5):
            driver.send(cmd(vx=0.1 * seq, seq=seq))
        assert wait_for(lambda: (driver.poll(), driver.acked)[1] == 5)
        assert [r[1][0] for r in firmware.received if r[1]] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
        assert driver.healthy and driver.unacked == 0
    finally:
        driver.close()
        assert wait_for(lambda: firmware.received[-1:] == [("S", None)])  # close sends a stop
        firmware.stop_event.set()
        os.close(master)
        os.close(slave)


@pytest.mark.integration
def test_a_silent_controller_makes_the_driver_unhealthy() -> None:
    master, slave = os.openpty()
    firmware = MotorControllerEmulator(master, answer=False)
    firmware.start()
    driver = SerialMotorDriver(os.ttyname(slave), max_unacked=3)
    try:
        for seq in range(5):
            driver.send(cmd(seq=seq))
        assert wait_for(lambda: len(firmware.received) == 5)
        driver.poll()
        assert not driver.healthy and driver.unacked == 5
    finally:
        firmware.stop_event.set()
        driver.close()
        os.close(master)
        os.close(slave)


@pytest.mark.unit
def test_serial_loopback_url_sees_its_own_lines_as_garbage() -> None:
    driver = SerialMotorDriver("loop://")
    driver.send(cmd())
    driver.poll()
    assert driver.garbage == 1 and not driver.healthy and "unexpected answer" in driver.last_error
    driver.close()


@pytest.mark.unit
def test_an_unopenable_port_names_the_setting() -> None:
    with pytest.raises(ConnectionError, match=r"executor\.serial_url"):
        SerialMotorDriver("/dev/definitely-not-a-tty")


@pytest.mark.unit
def test_serial_errors_are_counted() -> None:
    port = serial.serial_for_url("loop://", timeout=0)
    driver = SerialMotorDriver("loop://", port=port)
    port.write(b"ERR overcurrent\nOK\n")  # what a controller would answer
    driver.poll()
    assert driver.errors == 1 and driver.acked == 1 and driver.last_error == "overcurrent"
    driver.close()


# --------------------------------------------------------------------------- ROS 2 Twist


@pytest.mark.unit
def test_twist_cdr_bytes() -> None:
    payload = twist_cdr(0.5, -0.25, 1.0)
    assert len(payload) == TWIST_CDR_SIZE == 52
    assert payload[:4] == CDR_LE_HEADER == b"\x00\x01\x00\x00"
    # linear.x = 0.5 is 0x3FE0000000000000, little-endian
    assert payload[4:12] == bytes.fromhex("000000000000e03f")
    assert payload[12:20] == struct.pack("<d", -0.25)
    assert payload[20:44] == bytes(24)  # linear.z, angular.x, angular.y
    assert payload[44:52] == bytes.fromhex("000000000000f03f")
    assert parse_twist_cdr(payload) == (0.5, -0.25, 0.0, 0.0, 0.0, 1.0)
    big_endian = b"\x00\x00\x00\x00" + struct.pack(">6d", 1, 2, 3, 4, 5, 6)
    assert parse_twist_cdr(big_endian) == (1, 2, 3, 4, 5, 6)
    with pytest.raises(ValueError, match="52"):
        parse_twist_cdr(payload[:-1])


@pytest.mark.unit
def test_rmw_zenoh_attachment_layout() -> None:
    gid = bytes(range(16))
    att = rmw_zenoh_attachment(7, 123, gid)
    expected = (
        b"\x0fsequence_number"
        + struct.pack("<q", 7)
        + b"\x10source_timestamp"
        + struct.pack("<q", 123)
        + b"\x0asource_gid"
        + b"\x10"
        + gid
    )
    assert att == expected


@pytest.mark.integration
def test_ros2_driver_publishes_twist_cdr_on_the_bus(router: Router) -> None:
    received: list[tuple[bytes, bytes | None]] = []
    sub = router.session.declare_subscriber(
        "cmd_vel",
        lambda s: received.append(
            (s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment is not None else None)
        ),
    )
    session = router.client()
    try:
        driver = Ros2TwistDriver(session, "cmd_vel", robot_id="testbot")
        time.sleep(0.3)  # let the subscription propagate to the client
        driver.send(cmd(vx=0.3, wz=0.2))
        assert wait_for(lambda: len(received) == 1)
        payload, attachment = received[0]
        assert parse_twist_cdr(payload) == pytest.approx((0.3, 0.0, 0.0, 0.0, 0.0, 0.2))
        assert attachment is not None and attachment.startswith(b"\x0fsequence_number")
        driver.close()
    finally:
        sub.undeclare()
        session.close()
