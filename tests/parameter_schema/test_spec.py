"""ParamSpec declared beside a dataclass field (spec_field / field_specs) and its messages."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pytest

from parameter_schema.spec import ParamSpec, field_spec, field_specs, spec_field


@dataclass(frozen=True)
class _Example:
    length: float = spec_field(0.5, "m", "a length", minimum=0.0, exclusive_minimum=True, maximum=2.0,
                               maximum_reason="longer than the rig")
    count: int = spec_field(3, "", "a count", minimum=1)
    mode: str = spec_field("a", "", "a mode", choices=("a", "b"))


def test_field_specs_are_named_after_their_fields_in_field_order() -> None:
    specs = field_specs(_Example)
    assert [s.name for s in specs] == ["length", "count", "mode"]
    assert [s.default for s in specs] == [f.default for f in dataclasses.fields(_Example)]
    assert [s.kind for s in specs] == ["float", "int", "str"]
    assert specs[0].unit == "m" and specs[0].maximum == 2.0 and specs[0].exclusive_minimum


def test_a_field_without_a_spec_is_named() -> None:
    @dataclass
    class Bare:
        speed: float = 1.0

    assert field_spec(dataclasses.fields(Bare)[0]) is None
    with pytest.raises(TypeError, match=r"Bare.speed has no parameter spec"):
        field_specs(Bare)


def test_the_subject_names_what_is_checked_and_the_reason_of_the_maximum_is_given() -> None:
    length, count, mode = field_specs(_Example)
    with pytest.raises(ValueError, match=r"^the length must be <= 2 \(longer than the rig\), got 3.0$"):
        length.check(3.0, "the length")
    with pytest.raises(ValueError, match=r"^length must be > 0, got 0.0$"):
        length.check(0)
    with pytest.raises(ValueError, match=r"^parameter count must be int, got 2.5$"):
        count.check(2.5)
    assert count.check(2.0) == 2 and isinstance(count.check(2.0), int)
    assert mode.validate("c", "road mode") == "road mode must be one of a, b, got 'c'"


def test_a_spec_is_one_frozen_value_renamed_not_copied_field_by_field() -> None:
    spec = field_specs(_Example)[0]
    renamed = dataclasses.replace(spec, name="profile.length")
    assert renamed.name == "profile.length"
    assert dataclasses.replace(renamed, name=spec.name) == spec
    assert isinstance(renamed, ParamSpec)
