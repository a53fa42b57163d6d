"""``ParamSpec``: one parameter's name, type, default, unit, range, choices and description.

The one shape of a parameter in the rig. A node declares its ROS parameters from a tuple of them
(``rig_runtime.ros_runtime.declare_from_specs``), the scenario loader checks scenario files
against the same tuples, docs/parameters.md is generated from them; a road profile's fields and a
law's gains carry theirs beside the field (``spec_field``), and the road and controller nodes turn
those into namespaced node rows (``bump.amplitude``, ``ii.p1``) by renaming, not by copying fields.

Pure Python (no ROS, no numpy), in a package of its own so the pure core (road profiles, laws)
can depend on it without depending on the node runtime.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

ParamValue = bool | int | float | str | tuple[float, ...] | tuple[str, ...]
ARRAY_ITEMS = ("float", "str")  # what a ParamSpec's array holds (its ``array_of``)
SPEC_METADATA_KEY = "parameter_spec"  # where ``spec_field`` keeps a field's ParamSpec


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: the type is the type of ``default``; ranges are inclusive.

    ``exclusive_minimum`` makes ``minimum`` strict (ROS ranges are inclusive, so the strict
    bound is checked by ``validate``). ``maximum_reason`` says why ``maximum`` is where it is (the
    refusal and the docs give it). ``length`` fixes the size of an array parameter. A tuple
    default is an array of ``array_of`` items: "float" or "str" (said, not inferred, because an
    empty default has no items to tell by). ``read_only``: a node refuses a change once started.
    """

    name: str
    default: ParamValue
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    length: int | None = None
    array_of: str = "float"
    maximum_reason: str = ""

    def __post_init__(self) -> None:
        if self.array_of not in ARRAY_ITEMS:
            raise ValueError(f"parameter {self.name}: array_of must be one of {', '.join(ARRAY_ITEMS)}, "
                             f"got {self.array_of!r}")
        if isinstance(self.default, tuple):
            self.coerce(self.default)  # a default that breaks its own type is a programming error

    @property
    def kind(self) -> str:
        """bool | int | float | str | float_array | str_array."""
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "int"
        if isinstance(self.default, float):
            return "float"
        if isinstance(self.default, str):
            return "str"
        return f"{self.array_of}_array"

    def describe(self, with_unit: bool = True) -> str:
        """Description with unit and allowed values, as shown by `ros2 param describe`."""
        parts = [self.description]
        if self.unit and with_unit:
            parts.append(f"[{self.unit}]")
        if self.choices:
            parts.append(f"one of: {', '.join(self.choices)}")
        if self.minimum is not None or self.maximum is not None:
            low = "-inf" if self.minimum is None else f"{self.minimum:g}"
            high = "inf" if self.maximum is None else f"{self.maximum:g}"
            left = "(" if self.exclusive_minimum else "["
            parts.append(f"range {left}{low}, {high}]")
        return " ".join(parts)

    def coerce(self, value: Any, subject: str | None = None) -> ParamValue:
        """The value in this parameter's type (an int for a float is widened: `2` means 2.0).

        Raises ``ValueError`` naming the parameter (or ``subject``, e.g. "road profile 'bump'
        parameter 'start'") if the value cannot be that type; this is the int-vs-double trap of
        ROS params files turned into a clear message.
        """
        kind = self.kind
        if kind == "bool":
            if isinstance(value, bool):
                return value
        elif kind == "int":
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            if isinstance(value, float) and value.is_integer():
                return int(value)
        elif kind == "float":
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return float(value)
        elif kind == "str":
            if isinstance(value, str):
                return value
        elif kind == "str_array":
            if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
                return tuple(value)
        elif isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            return tuple(float(v) for v in value)
        raise ValueError(f"{subject or f'parameter {self.name}'} must be {kind}, got {value!r}")

    def validate(self, value: Any, subject: str | None = None) -> str | None:
        """None if ``value`` (already of the right type) is allowed, else the reason (which names
        the parameter, or ``subject``)."""
        who = subject or self.name
        if self.choices and value not in self.choices:
            return f"{who} must be one of {', '.join(self.choices)}, got {value!r}"
        if self.kind.endswith("_array") and self.length is not None and len(value) != self.length:
            return f"{who} needs {self.length} values, got {len(value)}"
        if self.kind == "float_array":
            values = list(value)
        elif self.kind in ("int", "float"):
            values = [value]
        else:
            return None
        for v in values:
            if not math.isfinite(v):
                return f"{who} must be finite, got {v!r}"
            if self.minimum is not None:
                if self.exclusive_minimum and not v > self.minimum:
                    return f"{who} must be > {self.minimum:g}, got {v!r}"
                if not self.exclusive_minimum and v < self.minimum:
                    return f"{who} must be >= {self.minimum:g}, got {v!r}"
            if self.maximum is not None and v > self.maximum:
                because = f" ({self.maximum_reason})" if self.maximum_reason else ""
                return f"{who} must be <= {self.maximum:g}{because}, got {v!r}"
        return None

    def check(self, value: Any, subject: str | None = None) -> ParamValue:
        """Coerce and validate; ``ValueError`` with the reason if not allowed."""
        coerced = self.coerce(value, subject)
        reason = self.validate(coerced, subject)
        if reason:
            raise ValueError(reason)
        return coerced


# --- a dataclass field's spec, declared beside the field ---


def spec_field(default: ParamValue, unit: str, doc: str, **schema: Any) -> Any:
    """A dataclass field whose ``ParamSpec`` (unit, doc, range, choices: ``schema``) sits in its
    metadata; ``field_specs`` names it after the field. ``ValueError`` for a bad schema keyword.

    Typed ``Any`` like ``dataclasses.field``: the annotation of the field is its type.
    """
    spec = ParamSpec("", default, unit, doc, **schema)
    return dataclasses.field(default=default, metadata={SPEC_METADATA_KEY: spec})


def field_spec(field: dataclasses.Field[Any]) -> ParamSpec | None:
    """The ``ParamSpec`` a field was declared with (``spec_field``), named after it; None without."""
    spec = field.metadata.get(SPEC_METADATA_KEY)
    return dataclasses.replace(spec, name=field.name) if isinstance(spec, ParamSpec) else None


_FIELD_SPECS: dict[type, tuple[ParamSpec, ...]] = {}  # per class: a gains or plant object checks its
# fields against them at every construction


def field_specs(cls: type) -> tuple[ParamSpec, ...]:
    """One ``ParamSpec`` per field of the dataclass ``cls``, in field order.

    ``TypeError`` naming the field when one was not declared with ``spec_field`` (a programming
    error: every parameter field says its unit and meaning).
    """
    cached = _FIELD_SPECS.get(cls)
    if cached is not None:
        return cached
    specs = []
    for f in dataclasses.fields(cls):
        spec = field_spec(f)
        if spec is None:
            raise TypeError(f"{cls.__name__}.{f.name} has no parameter spec (declare it with spec_field)")
        specs.append(spec)
    _FIELD_SPECS[cls] = tuple(specs)
    return _FIELD_SPECS[cls]
