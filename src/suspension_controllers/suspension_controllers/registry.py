"""Controllers by name, and the gain parameters the ROS node declares (``<name>.<gain>``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.adaptive_backstepping import AdaptiveBackstepping
from suspension_controllers.adaptive_immersion_invariance import AdaptiveImmersionInvariance
from suspension_controllers.backstepping import Backstepping
from suspension_controllers.base import Controller
from suspension_controllers.gains import GAIN_SETS, ControllerGains
from suspension_controllers.immersion_invariance import ImmersionInvariance
from suspension_controllers.passive import Passive
from suspension_controllers.zero_force import ZeroForce

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        Passive,
        ZeroForce,
        Backstepping,
        ImmersionInvariance,
        AdaptiveImmersionInvariance,
        AdaptiveBackstepping,
    )
}


def controller_class(name: str) -> type[Controller]:
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        valid = ", ".join(CONTROLLERS)
        raise ValueError(f"unknown controller {name!r}; valid controllers: {valid}") from None


def make_gains(name: str, gain_set: str = "paper", **gain_overrides: float) -> ControllerGains:
    """The gains of controller ``name`` from a named set, with overrides (validated)."""
    return controller_class(name).gains_type.from_set(gain_set, **gain_overrides)


def make_controller(
    name: str, plant_params: PlantParameters | None = None, gain_set: str = "paper", **gain_overrides: float
) -> Controller:
    """A controller by name; unknown name, gain set or gain, or an invalid value -> ValueError."""
    cls = controller_class(name)
    return cls(plant_params, make_gains(name, gain_set, **gain_overrides))


@dataclass(frozen=True)
class GainParameter:
    """One gain as a ROS parameter: ``name`` is namespaced, e.g. ``ii.p1``."""

    name: str
    controller: str
    gain: str
    value: float
    unit: str
    doc: str
    constraint: str  # "positive" (> 0) or "non_negative" (>= 0)


def gain_parameters(
    gain_set: str = "paper", controllers: tuple[str, ...] | None = None
) -> list[GainParameter]:
    """Every gain of every controller (or of ``controllers``) with its value in ``gain_set``."""
    out = []
    for name in controllers if controllers is not None else tuple(CONTROLLERS):
        gains = make_gains(name, gain_set)
        for f in gains.fields():
            value = getattr(gains, f.name)
            out.append(GainParameter(f"{name}.{f.name}", name, f.name, value, f.unit, f.doc, f.constraint))
    return out


def gain_sets() -> dict[str, str]:
    """Gain set name -> description."""
    return dict(GAIN_SETS)


def describe() -> dict[str, Any]:
    """Controllers, their error coordinates and gain fields, and the gain sets (for docs and --help)."""
    return {
        "gain_sets": gain_sets(),
        "controllers": {
            name: {
                "error_names": cls.error_names,
                "adaptive": cls.adaptive,
                "gains": {f.name: (f.unit, f.doc, f.constraint) for f in cls.gains_type.fields()},
            }
            for name, cls in CONTROLLERS.items()
        },
    }
