"""Base drivers: where a VelocityCommand goes once the controller has made it.

Every driver has ``name``, ``send(cmd)``, ``healthy`` and ``close()``:

- ``sim``: publish VelocityCommand on ``base/cmd`` (the simulator's base subscribes it);
- ``serial``: a motor controller on a serial line (:mod:`.serial_motor`, line protocol);
- ``ros2``: a geometry_msgs/Twist in CDR on a Zenoh key (:mod:`.ros2_twist`), for
  zenoh-bridge-ros2dds and rmw_zenoh robots.
"""

from __future__ import annotations

from typing import Protocol

from iros.shared.messages import VelocityCommand


class BaseDriver(Protocol):
    name: str

    @property
    def healthy(self) -> bool: ...

    def send(self, command: VelocityCommand) -> None: ...

    def close(self) -> None: ...
