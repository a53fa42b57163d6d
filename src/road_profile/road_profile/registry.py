"""Road profiles by name, with a parameter table for nodes, scenario files and docs.

``PROFILES`` maps a profile name to its ``ProfileSpec``: the class and one
``parameter_schema.spec.ParamSpec`` per parameter (name, default, unit, description, range,
choices), as declared beside the class's fields (``spec_field``); the road node declares them as
its ``<profile>.<parameter>`` ROS parameters by renaming them.
"""

from __future__ import annotations

from dataclasses import dataclass

from parameter_schema.spec import ParamSpec, field_specs
from road_profile.iso8608 import ISO8608Road
from road_profile.profiles import CosineBump, FlatRoad, RoadProfile, SineRoad, StepRoad


@dataclass(frozen=True)
class ProfileSpec:
    """A road profile by name: its class, its one-line description and its parameters' specs."""

    name: str
    cls: type
    description: str
    parameters: tuple[ParamSpec, ...]

    def parameter(self, name: str) -> ParamSpec:
        for spec in self.parameters:
            if spec.name == name:
                return spec
        known = ", ".join(p.name for p in self.parameters) or "none"
        raise ValueError(f"road profile {self.name!r} has no parameter {name!r}; known: {known}")


def _spec(name: str, cls: type) -> ProfileSpec:
    doc = (cls.__doc__ or "").strip().splitlines()[0]
    return ProfileSpec(name=name, cls=cls, description=doc, parameters=field_specs(cls))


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
    checked = {key: spec.parameter(key).check(value, f"road profile {name!r} parameter {key!r}")
               for key, value in params.items()}
    profile: RoadProfile = spec.cls(**checked)
    return profile
