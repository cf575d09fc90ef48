"""geometry_msgs/msg/Twist as CDR bytes on a Zenoh key, for ROS 2 robots.

Twist is two Vector3 (linear, angular) of three float64 each. The CDR little-endian
payload is the 4-byte encapsulation header ``00 01 00 00`` (CDR_LE, options 0) followed by
the six doubles in order linear.x, linear.y, linear.z, angular.x, angular.y, angular.z;
every double sits at an 8-aligned offset from the end of the header, so there is no
padding: 52 bytes in all.

- zenoh-bridge-ros2dds maps the ROS topic ``/cmd_vel`` to the Zenoh key ``cmd_vel`` and
  forwards the CDR payload to DDS as is.
- rmw_zenoh robots subscribe ``<domain>/<topic>/<type>/<type hash>`` (e.g.
  ``0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_…``; read yours with
  ``ros2 topic info -v`` or the router's admin space) and expect an attachment with the
  sequence number, source timestamp and a 16-byte gid, which :func:`rmw_zenoh_attachment`
  writes.

ROS Twist carries no time-to-live: the robot's own command timeout (e.g. ros2_control's
``cmd_vel_timeout``) must stop it when commands stop, which they do on every stop path.
"""

from __future__ import annotations

import hashlib
import struct
import time

import zenoh

from iros.shared.messages import VelocityCommand

CDR_LE_HEADER = b"\x00\x01\x00\x00"
TWIST_CDR_SIZE = 4 + 6 * 8


def twist_cdr(vx: float, vy: float, wz: float) -> bytes:
    """The CDR (little-endian) serialisation of a planar geometry_msgs/Twist."""
    return CDR_LE_HEADER + struct.pack("<6d", vx, vy, 0.0, 0.0, 0.0, wz)


def parse_twist_cdr(payload: bytes) -> tuple[float, float, float, float, float, float]:
    """The six doubles of a CDR Twist (either endianness), for checks and bridges."""
    if len(payload) != TWIST_CDR_SIZE:
        raise ValueError(f"a CDR Twist has {TWIST_CDR_SIZE} bytes, got {len(payload)}")
    header = payload[:4]
    if header == CDR_LE_HEADER:
        order = "<"
    elif header == b"\x00\x00\x00\x00":
        order = ">"
    else:
        raise ValueError(f"unknown CDR encapsulation {header.hex()}")
    return struct.unpack(f"{order}6d", payload[4:])


def _leb128(n: int) -> bytes:
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _zstr(text: str) -> bytes:
    data = text.encode("utf-8")
    return _leb128(len(data)) + data


def rmw_zenoh_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's per-sample attachment (zenoh-ext serialisation: keyed int64s and a gid)."""
    if len(gid) != 16:
        raise ValueError(f"gid must be 16 bytes, got {len(gid)}")
    return (
        _zstr("sequence_number")
        + struct.pack("<q", sequence_number)
        + _zstr("source_timestamp")
        + struct.pack("<q", source_timestamp_ns)
        + _zstr("source_gid")
        + _leb128(16)
        + gid
    )


class Ros2TwistDriver:
    name = "ros2"

    def __init__(
        self, session: zenoh.Session, key: str, *, attachment: bool = True, robot_id: str = ""
    ) -> None:
        self.key = key
        self.attachment = attachment
        self.gid = hashlib.sha256(f"iros-executor/{robot_id}/{key}".encode()).digest()[:16]
        self.sent = 0
        self._pub = session.declare_publisher(
            key,
            reliability=zenoh.Reliability.RELIABLE,
            congestion_control=zenoh.CongestionControl.DROP,
            express=True,
        )

    @property
    def healthy(self) -> bool:
        return True

    def send(self, command: VelocityCommand) -> None:
        self.sent += 1
        payload = twist_cdr(command.vx, command.vy, command.wz)
        if self.attachment:
            extra = rmw_zenoh_attachment(self.sent, time.time_ns(), self.gid)
            self._pub.put(payload, attachment=extra)
        else:
            self._pub.put(payload)

    def close(self) -> None:
        self._pub.undeclare()
