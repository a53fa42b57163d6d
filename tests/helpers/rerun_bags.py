"""A small rig run as a bag, with the parts a rerun changes under the test's control.

What differs between two runs of the same scenario (run ids, wall-clock compute times, the whole of
/plant/timing, a state resent by the reliable transport) is set by the arguments, next to what must
not differ (a body position, a law error, the plant facts in custom_data): for the fingerprint and
the report's keep-or-replace of committed bags.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from mcap_ros2._dynamic import serialize_dynamic

from bag_fixtures import RIG_QOS, load_definition
from suspension_bags.metadata import TopicInfo
from suspension_bags.writer import BagWriter

RUN_TYPES = {
    "/plant/state": "suspension_interfaces/msg/PlantState",
    "/controller/status": "suspension_interfaces/msg/ControllerStatus",
    "/plant/timing": "suspension_interfaces/msg/RigTiming",
}
RUN_STEPS = 20


def write_run(
    bag: Path,
    run_id: str,
    seed: float,
    *,
    resend: tuple[int, ...] = (),
    position_change: float = 0.0,
    law_errors_at: int = -1,
    custom: dict[str, str] | None = None,
    without: tuple[str, ...] = (),
) -> Path:
    """Write ``bag``: RUN_STEPS steps at 1 kHz of RUN_TYPES' topics except ``without``.

    ``seed`` scales the wall-clock fields; ``resend`` steps have their state written twice;
    ``position_change`` is added to the body position of step 5; ``law_errors_at`` is the step
    whose status counts a law error."""
    writer = BagWriter(bag, chunk_size=1024, definition_loader=load_definition, custom_data=custom)
    encode: dict[str, Callable[[Any], bytes]] = {}
    for topic, type_name in RUN_TYPES.items():
        if topic in without:
            continue
        writer.add_topic(TopicInfo(topic, type_name, RIG_QOS))
        definition = writer.definition(type_name)
        assert "string run_id" in definition  # every rig message names its run
        encode[topic] = serialize_dynamic(type_name, definition)[type_name]
    for k in range(RUN_STEPS):
        header = {"stamp": {"sec": 0, "nanosec": k * 1_000_000}, "frame_id": ""}
        messages = {
            "/plant/state": {
                "header": header,
                "run_id": run_id,
                "step": k,
                "body_position": 1e-3 * k + (position_change if k == 5 else 0.0),
            },
            "/controller/status": {
                "header": header,
                "run_id": run_id,
                "state_step": k,
                "controller": "ii",
                "error_names": ["eta1", "eta2"],
                "error_coordinates": [0.1 * k, -0.2 * k],
                "command": 0.01 * k,
                "compute_time": seed * (k + 1),  # wall time: differs in every run
                "law_errors": 1 if k == law_errors_at else 0,
            },
            "/plant/timing": {"header": header, "run_id": run_id, "step": k, "period": seed + k},
        }
        for topic, message in messages.items():
            if topic in encode:
                for _ in range(2 if (topic == "/plant/state" and k in resend) else 1):
                    writer.write(topic, k * 1_000_000, encode[topic](message))
    writer.close()
    return bag
