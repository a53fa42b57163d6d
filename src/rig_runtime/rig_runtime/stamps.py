"""A ``builtin_interfaces/Time`` stamp in seconds, one float expression for every reader.

The controller's stamp check, the bag comparison, the recorded road and the player all turn
stamps into seconds; bags are compared with the offline simulator bit for bit, so they must all
round the same way (``sec + nanosec * 1e-9``; ``(sec * 10**9 + nanosec) / 1e9`` can differ in the
last bit). Pure: a stamp is anything with ``sec`` and ``nanosec`` (an rclpy message, a message
decoded from a bag), so the offline side can use it without rclpy.
"""

from __future__ import annotations

from typing import Protocol


class Stamp(Protocol):
    @property
    def sec(self) -> int: ...

    @property
    def nanosec(self) -> int: ...


def seconds(stamp: Stamp) -> float:
    """The stamp's time [s]."""
    return stamp.sec + stamp.nanosec * 1e-9
