"""make_profile and the PROFILES parameter table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from road_profile.iso8608 import ISO8608Road
from road_profile.profiles import CosineBump
from road_profile.registry import PROFILES, make_profile


def test_every_profile_lists_its_parameters_with_units_and_defaults():
    assert set(PROFILES) >= {"flat", "bump", "step", "sine", "iso8608"}
    for name, spec in PROFILES.items():
        fields = {f.name: f.default for f in dataclasses.fields(spec.cls)}
        assert {p.name: p.default for p in spec.parameters} == fields
        for p in spec.parameters:
            assert p.description
            assert isinstance(p.unit, str)
        # the defaults build the profile
        profile = make_profile(name)
        h, r = profile.sample(np.linspace(0, 1, 5))
        assert h.shape == r.shape == (5,)


def test_units_of_the_bump():
    units = {p.name: p.unit for p in PROFILES["bump"].parameters}
    assert units == {"amplitude": "m", "start": "s", "duration": "s"}


def test_make_profile_passes_parameters():
    bump = make_profile("bump", amplitude=0.02, start=1, duration=0.5)
    assert bump == CosineBump(amplitude=0.02, start=1.0, duration=0.5)
    assert isinstance(bump.start, float)
    road = make_profile("iso8608", road_class="B", seed=3.0, speed=25)
    assert road == ISO8608Road(road_class="B", seed=3, speed=25.0)


def test_unknown_profile_names_it_and_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown road profile 'pothole'.*bump"):
        make_profile("pothole")


def test_unknown_parameter_names_it():
    with pytest.raises(ValueError, match=r"'bump' has no parameter 'height'.*amplitude"):
        make_profile("bump", height=0.1)


@pytest.mark.parametrize(
    "name, params, where",
    [
        ("bump", {"duration": -1.0}, "duration"),
        ("bump", {"amplitude": "high"}, "amplitude"),
        ("bump", {"amplitude": True}, "amplitude"),
        ("iso8608", {"road_class": "Q"}, "road_class"),
        ("iso8608", {"seed": 2.5}, "seed"),
        ("iso8608", {"harmonics": 0}, "harmonics"),
        ("sine", {"frequency": float("nan")}, "frequency"),
    ],
)
def test_bad_values_name_the_parameter(name, params, where):
    with pytest.raises(ValueError, match=where):
        make_profile(name, **params)


def test_ranges_are_declared_for_nodes():
    iso = {p.name: p for p in PROFILES["iso8608"].parameters}
    assert iso["road_class"].choices == tuple("ABCDEFGH")
    assert iso["speed"].minimum == 0.0 and iso["speed"].exclusive_minimum
    with pytest.raises(ValueError, match="speed"):
        iso["speed"].check(0.0)
