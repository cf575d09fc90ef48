"""The simulator's base (and the command record): VelocityCommand on ``base/cmd``."""

from __future__ import annotations

from iros.shared.messages import VelocityCommand
from iros.shared.runtime import Publisher


class BusBaseDriver:
    """Publishes each command, TTL included; the base stops by itself when the TTL runs out."""

    name = "sim"

    def __init__(self, publisher: Publisher[VelocityCommand]) -> None:
        self.publisher = publisher

    @property
    def healthy(self) -> bool:
        return True

    def send(self, command: VelocityCommand) -> None:
        self.publisher.put(command)

    def close(self) -> None:
        """The publisher belongs to the node, which undeclares it."""
