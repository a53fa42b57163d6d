"""A fault's bag read back with the independent reader ``rosbags``, and what the checks ask of it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.validity import POSITION_LIMIT, PRESSURE_LIMIT_FACTOR
from rig_runtime.rig_topics import CLOCK, RUN_VERDICT
from suspension_rig.faults.settings import STEPPED_TOPICS, TOPIC_LABELS


@dataclass
class BagContents:
    readable: bool
    error: str = ""
    messages: dict[str, list[Any]] = field(default_factory=dict)  # topic -> decoded messages
    custom_data: dict[str, str] = field(default_factory=dict)
    metadata_present: bool = False

    def steps(self, topic: str) -> list[int]:
        out = []
        for msg in self.messages.get(topic, []):
            step = getattr(msg, "step", None)
            if step is None:
                step = getattr(msg, "state_step", None)
            if step is not None:
                out.append(int(step))
        return out

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))


def read_bag(bag: Path) -> BagContents:
    """Every message of ``bag`` decoded by ``rosbags`` (the rig's types from the bag's own schemas)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from suspension_bags.errors import BagFormatError
    from suspension_bags.metadata import read_custom_data

    bag = Path(bag)
    contents = BagContents(readable=False, metadata_present=(bag / "metadata.yaml").is_file())
    if contents.metadata_present:
        try:
            contents.custom_data = read_custom_data(bag)
        except BagFormatError as exc:  # names the file and why (not UTF-8, not YAML, not rosbag2)
            contents.error = f"metadata.yaml: {exc}"
    try:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        with Reader(bag) as reader:
            types: dict[str, Any] = {}
            for connection in reader.connections:
                if connection.msgtype.startswith("suspension_interfaces/"):
                    types.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            typestore.register(types)
            for connection, _timestamp, raw in reader.messages():
                contents.messages.setdefault(connection.topic, []).append(
                    typestore.deserialize_cdr(raw, connection.msgtype))
    except Exception as exc:  # noqa: BLE001 (any failure of the reader means: not readable)
        contents.error = f"rosbags: {type(exc).__name__}: {exc}".splitlines()[0]
        return contents
    contents.readable = True
    return contents


def samples_figure(contents: BagContents, expected_steps: int) -> str:
    """``state 1001/1001, road 560/1001, ...``: distinct steps recorded vs expected per topic (steps
    0..N); repeats (a state re-sent while the plant waited, and its answer) are counted apart."""
    parts = []
    for topic in (*STEPPED_TOPICS, RUN_VERDICT):
        expected = 1 if topic == RUN_VERDICT else expected_steps + 1
        count = contents.count(topic)
        distinct = len(set(contents.steps(topic))) if topic != RUN_VERDICT else count
        repeats = f" (+{count - distinct} repeated)" if count > distinct and topic != CLOCK else ""
        parts.append(f"{TOPIC_LABELS[topic]} {distinct if topic != CLOCK else count}/{expected}{repeats}")
    return ", ".join(parts)


def contiguous_from_zero(steps: Iterable[int]) -> tuple[bool, int]:
    """(the distinct steps are exactly 0..last, last step); (True, -1) for none. A repeated step (a
    re-sent state) is no gap."""
    ordered = sorted(set(steps))
    if not ordered:
        return True, -1
    return ordered == list(range(ordered[-1] + 1)), ordered[-1]


def physical_state(states: Sequence[Any], params: PlantParameters | None = None) -> tuple[bool, str]:
    """Are the recorded states physical? (finite; travel within the stroke; validity's bounds)."""
    params = params or PlantParameters()
    if not states:
        return False, "no states recorded"
    worst_travel = worst_pressure = worst_spool = worst_position = 0.0
    for s in states:
        values = (s.body_position, s.body_velocity, s.wheel_position, s.wheel_velocity, s.load_pressure,
                  s.spool_position)
        if not all(math.isfinite(v) for v in values):
            return False, f"non-finite state at step {s.step}"
        worst_travel = max(worst_travel, abs(s.body_position - s.wheel_position))
        worst_position = max(worst_position, abs(s.body_position), abs(s.wheel_position))
        worst_pressure = max(worst_pressure, abs(s.load_pressure) / params.p_s)
        worst_spool = max(worst_spool, abs(s.spool_position))
    text = (f"max |travel| {worst_travel:.4f} m (limit {params.travel_limit:g}), max |P_L| "
            f"{worst_pressure:.2f} P_s, max |spool| {worst_spool * 1e3:.2f} mm (stop "
            f"{params.spool_limit * 1e3:g})")
    ok = (worst_travel <= params.travel_limit and worst_position <= POSITION_LIMIT
          and worst_pressure <= PRESSURE_LIMIT_FACTOR and worst_spool <= params.spool_limit * (1 + 1e-9))
    return ok, text


def summary_physical(summary: Mapping[str, Any], params: PlantParameters | None = None) -> tuple[bool, str]:
    """The same from the plant's own summary (runs without a bag): not diverged, travel in the stroke."""
    params = params or PlantParameters()
    if not summary:
        return False, "no plant summary"
    travel = float(summary.get("max_abs_travel", math.nan))
    diverged = bool(summary.get("diverged"))
    ok = not diverged and math.isfinite(travel) and travel <= params.travel_limit
    return ok, f"max |travel| {travel:.4f} m (limit {params.travel_limit:g}), diverged {diverged}"


