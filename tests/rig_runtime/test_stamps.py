"""rig_runtime.stamps: stamps to seconds with the one float expression the bit-for-bit checks rely on."""

from __future__ import annotations

from types import SimpleNamespace

from builtin_interfaces.msg import Time

from rig_runtime.stamps import seconds


def test_seconds_is_sec_plus_nanosec_times_1e_minus_9_to_the_bit() -> None:
    # a stamp where the other common expression, (sec * 1e9 + nanosec) / 1e9, rounds the other way:
    # a change of the expression would change recorded times against the offline simulator
    sec, nanosec = 1, 300_000_004
    assert (sec * 1_000_000_000 + nanosec) / 1e9 != sec + nanosec * 1e-9
    assert seconds(SimpleNamespace(sec=sec, nanosec=nanosec)) == sec + nanosec * 1e-9


def test_seconds_reads_ros_messages_and_decoded_ones_alike() -> None:
    stamp = Time(sec=12, nanosec=345_000_000)
    assert seconds(stamp) == seconds(SimpleNamespace(sec=12, nanosec=345_000_000)) == 12 + 0.345
