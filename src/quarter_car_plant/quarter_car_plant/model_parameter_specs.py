"""The plant model as ROS parameters: one float ``ParamSpec`` per ``PlantParameters`` field.

The plant node declares them as ``model.*`` (the plant it simulates), the controller node as
``nominal.*`` (the plant its law believes); the scenario loader checks both against these tables.
"""

from __future__ import annotations

from typing import Mapping

from quarter_car_plant.parameters import PlantParameters
from rig_runtime.node_parameters import ParamSpec


def plant_model_specs(prefix: str, doc_prefix: str, read_only: bool = True) -> tuple[ParamSpec, ...]:
    """One float parameter per ``PlantParameters`` field, e.g. ``model.m_b``."""
    nominal = PlantParameters()
    non_negative = set(PlantParameters._NON_NEGATIVE)
    specs = []
    for name, (unit, doc) in PlantParameters.field_docs().items():
        specs.append(
            ParamSpec(
                f"{prefix}.{name}",
                float(getattr(nominal, name)),
                unit,
                f"{doc_prefix}: {doc}",
                minimum=0.0,
                exclusive_minimum=name not in non_negative,
                read_only=read_only,
            )
        )
    return tuple(specs)


def model_values(values: Mapping[str, float | int | str | bool], prefix: str) -> dict[str, float]:
    """The ``prefix.field`` entries of a parameter mapping, as PlantParameters keyword args."""
    start = prefix + "."
    return {k[len(start):]: float(v) for k, v in values.items() if k.startswith(start)}
