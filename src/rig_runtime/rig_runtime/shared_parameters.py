"""Parameters two nodes must share, and the one rule for them: follow the plant or refuse.

Pure logic, no ROS. The plant is the source of the run's timeline (``rate_hz``, ``duration``) and
of what it accepts in a command (its pipelined delay d, its substeps per sample). A node started
by hand that leaves a shared parameter at its "follow" value takes the plant's; one set to
another value than the plant's is refused at start-up with one line naming both values, instead
of a run that fails thousands of steps later (a road that ends early, commands the plant rejects).
``peer_parameters.fetch_parameters`` asks the plant for its values over its parameter service.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence


@dataclass(frozen=True)
class SharedParameter:
    """``name`` of this node must equal the plant's value (``from_plant`` computes it from the
    plant's parameters); ``follow`` is this node's value meaning "take the plant's" (None: none,
    the value must agree); ``applies(own)`` says when a difference matters (default: always)."""

    name: str
    unit: str
    plant_parameters: tuple[str, ...]
    from_plant: Callable[[Mapping[str, Any]], Any]
    follow: Any = None
    applies: Callable[[Mapping[str, Any]], bool] = lambda _own: True
    hint: str = ""


class SharedParameterMismatch(ValueError):
    """This node's value of a shared parameter is not the plant's (the message is one line)."""


def plant_pipeline_steps(plant: Mapping[str, Any]) -> int:
    """d of the plant's timing from its parameters (0 for same_period; ``auto`` is pipelined in
    realtime), as plant_node resolves it."""
    timing = plant.get("timing", "same_period")
    if timing == "auto":
        timing = "pipelined" if plant.get("mode") == "realtime" else "same_period"
    return int(plant["pipeline_steps"]) if timing == "pipelined" else 0


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    return bool(a == b)


def _show(value: Any, unit: str) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{text} {unit}".strip()


def plant_names(shared: Sequence[SharedParameter]) -> list[str]:
    """The plant parameters to ask for (each once, in order)."""
    names: list[str] = []
    for s in shared:
        names.extend(n for n in s.plant_parameters if n not in names)
    return names


def agree(node: str, plant: str, own: Mapping[str, Any], plant_values: Mapping[str, Any],
          shared: Sequence[SharedParameter]) -> dict[str, Any]:
    """This node's resolved values of ``shared``: the plant's where ``own`` follows it.

    ``SharedParameterMismatch`` (one line naming every parameter, both values and what to do) when
    a value set on this node differs from the plant's and the difference matters.
    """
    resolved: dict[str, Any] = {}
    mismatches: list[str] = []
    for s in shared:
        theirs = s.from_plant(plant_values)
        mine = own[s.name]
        if s.follow is not None and _same(mine, s.follow):
            resolved[s.name] = theirs
        elif _same(mine, theirs) or not s.applies(own):
            resolved[s.name] = mine
        else:
            hint = s.hint or f"leave it unset to follow the plant, or set {s.name}:={theirs!r}"
            mismatches.append(f"{s.name} is {_show(mine, s.unit)} but {plant} has "
                              f"{_show(theirs, s.unit)} ({hint})")
    if mismatches:
        raise SharedParameterMismatch(f"{node}: " + "; ".join(mismatches))
    return resolved
