"""A motor controller on a serial line, driven with a small text protocol.

Protocol (ASCII, one command per line, ``\\n`` terminated, host -> controller):

``V <vx> <vy> <wz> <ttl_ms>``
    body velocity: vx forward and vy left in m/s, wz counter-clockwise in rad/s (decimal
    numbers), valid for ``ttl_ms`` milliseconds (integer > 0). The controller must stop the
    wheels by itself when no newer ``V`` arrives within ``ttl_ms``.
``S``
    stop now.

The controller answers every line with ``OK`` or ``ERR <reason>`` (one line each). The
driver never blocks the control loop on the answer: it writes, then reads whatever
answers are already waiting, and reports unhealthy when more than ``max_unacked`` commands
are unanswered. Any pyserial URL works (``/dev/ttyUSB0``, ``rfc2217://host:port``,
``loop://``, a pty's slave path).
"""

from __future__ import annotations

import math

import serial

from iros.shared.messages import MAX_TTL_S, VelocityCommand


class ProtocolError(ValueError):
    """A line that is not a valid protocol command."""


def format_command(command: VelocityCommand) -> bytes:
    ttl_ms = max(1, round(command.ttl_s * 1000.0))
    return f"V {command.vx:.4f} {command.vy:.4f} {command.wz:.4f} {ttl_ms}\n".encode("ascii")


STOP_LINE = b"S\n"


def parse_command(line: bytes | str) -> tuple[str, tuple[float, float, float, int] | None]:
    """Parse one host line as a controller would: ("V", (vx, vy, wz, ttl_ms)) or ("S", None)."""
    text = (line.decode("ascii", "replace") if isinstance(line, bytes) else line).strip()
    parts = text.split()
    if parts == ["S"]:
        return "S", None
    if len(parts) != 5 or parts[0] != "V":
        raise ProtocolError(f"expected 'V <vx> <vy> <wz> <ttl_ms>' or 'S', got {text!r}")
    try:
        vx, vy, wz = (float(p) for p in parts[1:4])
        ttl_ms = int(parts[4])
    except ValueError:
        raise ProtocolError(f"numbers expected in {text!r}") from None
    if not all(math.isfinite(v) for v in (vx, vy, wz)):
        raise ProtocolError(f"non-finite velocity in {text!r}")
    if not 0 < ttl_ms <= MAX_TTL_S * 1000:
        raise ProtocolError(f"ttl_ms {ttl_ms} outside 1..{int(MAX_TTL_S * 1000)}")
    return "V", (vx, vy, wz, ttl_ms)


class SerialMotorDriver:
    name = "serial"

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = 115200,
        max_unacked: int = 10,
        port: serial.SerialBase | None = None,
    ) -> None:
        try:
            self.port = port or serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=0.05)
        except (serial.SerialException, ValueError) as exc:
            raise ConnectionError(f"executor.serial_url {url!r}: cannot open ({exc})") from None
        self.max_unacked = max_unacked
        self.sent = 0
        self.acked = 0
        self.errors = 0
        self.garbage = 0
        self.last_error = ""
        self._buffer = b""

    @property
    def unacked(self) -> int:
        return self.sent - self.acked - self.errors

    @property
    def healthy(self) -> bool:
        return self.unacked <= self.max_unacked and self.garbage == 0

    def _write(self, line: bytes) -> None:
        try:
            self.port.write(line)
        except serial.SerialTimeoutException:
            self.last_error = "write timed out"
        self.sent += 1
        self.poll()

    def send(self, command: VelocityCommand) -> None:
        self._write(format_command(command))

    def stop(self) -> None:
        self._write(STOP_LINE)

    def poll(self) -> None:
        """Read the answers that are already there, without waiting."""
        waiting = self.port.in_waiting
        if waiting:
            self._buffer += self.port.read(waiting)
        while b"\n" in self._buffer:
            raw, self._buffer = self._buffer.split(b"\n", 1)
            line = raw.strip().decode("ascii", "replace")
            if line == "OK":
                self.acked += 1
            elif line.startswith("ERR"):
                self.errors += 1
                self.last_error = line[3:].strip() or "ERR"
            elif line:
                self.garbage += 1
                self.last_error = f"unexpected answer {line!r}"

    def close(self) -> None:
        try:
            if self.port.is_open:
                self.stop()
        finally:
            self.port.close()
