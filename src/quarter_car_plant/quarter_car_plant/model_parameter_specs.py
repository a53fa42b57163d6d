"""The plant model as ROS parameters: one float ``ParamSpec`` per ``PlantParameters`` field.

The plant node declares them as ``model.*`` (the plant it simulates), the controller node as
``nominal.*`` (the plant its law believes); the scenario loader checks both against these tables.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from parameter_schema.spec import ParamSpec, field_specs
from quarter_car_plant.parameters import PlantParameters


def plant_model_specs(prefix: str, doc_prefix: str, read_only: bool = True) -> tuple[ParamSpec, ...]:
    """One float parameter per ``PlantParameters`` field, e.g. ``model.m_b``: the field's own spec
    (unit, bound), renamed into the namespace."""
    return tuple(
        dataclasses.replace(spec, name=f"{prefix}.{spec.name}",
                            description=f"{doc_prefix}: {spec.description}", read_only=read_only)
        for spec in field_specs(PlantParameters)
    )


def model_values(values: Mapping[str, float | int | str | bool], prefix: str) -> dict[str, float]:
    """The ``prefix.field`` entries of a parameter mapping, as PlantParameters keyword args."""
    start = prefix + "."
    return {k[len(start):]: float(v) for k, v in values.items() if k.startswith(start)}
