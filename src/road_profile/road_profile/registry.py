"""Road profiles by name, with a parameter table for nodes, scenario files and docs.

``PROFILES`` maps a profile name to its ``ProfileSpec``: the class and one ``ParameterSpec``
per parameter (name, default, unit, description, range, choices). The parameter specs use the
same field names as ``rig_runtime.node_parameters.ParamSpec`` so the road node can turn
them into ROS parameter declarations one to one (this core package imports nothing else).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from road_profile.iso8608 import CLASS_PSD_AT_REFERENCE, ISO8608Road
from road_profile.profiles import CosineBump, FlatRoad, RoadProfile, SineRoad, StepRoad


@dataclass(frozen=True)
class ParameterSpec:
    """One profile parameter; its type is the type of ``default``; ranges are inclusive
    unless ``exclusive_minimum``."""

    name: str
    default: float | int | str
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()

    def check(self, profile: str, value: Any) -> float | int | str:
        """The value in this parameter's type, or ``ValueError`` naming profile and parameter."""
        where = f"road profile {profile!r} parameter {self.name!r}"
        if isinstance(self.default, str):
            if not isinstance(value, str):
                raise ValueError(f"{where} must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ValueError(f"{where} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} must be a number [{self.unit}], got {value!r}")
        if isinstance(self.default, int):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(f"{where} must be an integer, got {value!r}")
            checked: float | int = int(value)
        else:
            checked = float(value)
        if not math.isfinite(checked):
            raise ValueError(f"{where} must be finite, got {value!r}")
        if self.minimum is not None:
            if self.exclusive_minimum and not checked > self.minimum:
                raise ValueError(f"{where} must be > {self.minimum:g} {self.unit}, got {value!r}")
            if not self.exclusive_minimum and checked < self.minimum:
                raise ValueError(f"{where} must be >= {self.minimum:g} {self.unit}, got {value!r}")
        if self.maximum is not None and checked > self.maximum:
            raise ValueError(f"{where} must be <= {self.maximum:g} {self.unit}, got {value!r}")
        return checked


@dataclass(frozen=True)
class ProfileSpec:
    name: str
    cls: type
    description: str
    parameters: tuple[ParameterSpec, ...]

    def parameter(self, name: str) -> ParameterSpec:
        for spec in self.parameters:
            if spec.name == name:
                return spec
        known = ", ".join(p.name for p in self.parameters) or "none"
        raise ValueError(f"road profile {self.name!r} has no parameter {name!r}; known: {known}")


# Ranges beyond what each class's __post_init__ checks are not repeated here; these are the
# ones a ROS parameter descriptor can show.
# Upper bounds: a quarter-car road, not a cliff. 0.5 m of bump or step is past any kerb a
# suspension meets (the travel limit is 8 cm); 100 m/s is 360 km/h; 1 kHz of road content is far
# above the wheel hop mode (~10 Hz) and at the rig's own sample rate.
_RANGES: dict[tuple[str, str], dict[str, Any]] = {
    ("bump", "amplitude"): {"minimum": -0.5, "maximum": 0.5},
    ("bump", "duration"): {"minimum": 0.0, "exclusive_minimum": True},
    ("step", "height"): {"minimum": -0.5, "maximum": 0.5},
    ("step", "rise_time"): {"minimum": 0.0},
    ("sine", "amplitude"): {"minimum": -0.5, "maximum": 0.5},
    ("sine", "frequency"): {"minimum": 0.0, "exclusive_minimum": True, "maximum": 1000.0},
    ("iso8608", "road_class"): {"choices": tuple(CLASS_PSD_AT_REFERENCE)},
    ("iso8608", "speed"): {"minimum": 0.0, "exclusive_minimum": True, "maximum": 100.0},
    ("iso8608", "seed"): {"minimum": 0},
    ("iso8608", "harmonics"): {"minimum": 1},
    ("iso8608", "min_spatial_frequency"): {"minimum": 0.0, "exclusive_minimum": True},
    ("iso8608", "max_spatial_frequency"): {"minimum": 0.0, "exclusive_minimum": True},
    ("iso8608", "waviness"): {"minimum": 0.0, "exclusive_minimum": True},
    ("iso8608", "fade_in"): {"minimum": 0.0},
}


def _spec(name: str, cls: type) -> ProfileSpec:
    params = tuple(
        ParameterSpec(
            name=f.name,
            default=f.default,  # type: ignore[arg-type]  # every profile field has a default
            unit=f.metadata["unit"],
            description=f.metadata["doc"],
            **_RANGES.get((name, f.name), {}),
        )
        for f in dataclasses.fields(cls)
    )
    doc = (cls.__doc__ or "").strip().splitlines()[0]
    return ProfileSpec(name=name, cls=cls, description=doc, parameters=params)


PROFILES: dict[str, ProfileSpec] = {
    name: _spec(name, cls)
    for name, cls in (
        ("flat", FlatRoad),
        ("bump", CosineBump),
        ("step", StepRoad),
        ("sine", SineRoad),
        ("iso8608", ISO8608Road),
    )
}


def make_profile(name: str, **params: object) -> RoadProfile:
    """The profile ``name`` with ``params`` (defaults for the rest).

    Unknown profile or parameter, a value of the wrong type or out of range: ``ValueError``
    naming it.
    """
    spec = PROFILES.get(name)
    if spec is None:
        raise ValueError(f"unknown road profile {name!r}; known: {', '.join(PROFILES)}")
    checked = {key: spec.parameter(key).check(name, value) for key, value in params.items()}
    profile: RoadProfile = spec.cls(**checked)
    return profile
