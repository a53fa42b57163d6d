"""The deadline trip without ROS: a controller that keeps missing its deadline is cut off for good."""

from __future__ import annotations

import pytest

from quarter_car_plant.deadline_trip import DeadlineTrip


def test_occasional_late_commands_never_trip() -> None:
    trip = DeadlineTrip(window_steps=100, max_late_share=0.5)
    # every other step late: 50 of 100, not more than half
    assert not any(trip.observe(k, late=k % 2 == 0) for k in range(10_000))
    assert trip.tripped_at is None and trip.reason == ""


def test_more_than_the_share_in_one_window_trips_and_latches() -> None:
    trip = DeadlineTrip(window_steps=10, max_late_share=0.5)
    flags = [False] * 20 + [True] * 6 + [False] * 30
    tripped = [trip.observe(k, late) for k, late in enumerate(flags)]
    assert tripped.index(True) == 25  # the 6th late step of the window: 6 of 10 > 5
    assert all(tripped[25:])  # latched: on-time commands after it change nothing
    assert trip.tripped_at == 25
    assert "step 25" in trip.reason and "6 of the last 10" in trip.reason


def test_the_window_must_be_full_before_it_trips() -> None:
    trip = DeadlineTrip(window_steps=10, max_late_share=0.5)
    assert not any(trip.observe(k, late=True) for k in range(9))
    assert trip.observe(9, late=True)


def test_share_one_disables_the_trip() -> None:
    trip = DeadlineTrip(window_steps=5, max_late_share=1.0)
    assert not any(trip.observe(k, late=True) for k in range(1000))


@pytest.mark.parametrize("window, share",
                         [(0, 0.5), (2.5, 0.5), (True, 0.5), (10, 0.0), (10, 1.5), (10, -1.0)])
def test_bad_settings_say_why(window: object, share: float) -> None:
    with pytest.raises(ValueError, match="trip"):
        DeadlineTrip(window, share)  # type: ignore[arg-type]


def test_the_late_share_before_the_trip_counts_only_the_steps_the_controller_drove() -> None:
    trip = DeadlineTrip(window_steps=10, max_late_share=0.5)
    # 200 steps, every 20th late (5 %), then a stall: 6 late in a row trips on the 6th
    flags = [k % 20 == 5 for k in range(200)] + [True] * 6 + [True] * 500
    for k, late in enumerate(flags):
        trip.observe(k, late)
    assert trip.tripped_at == 205
    assert trip.steps_before == 205  # steps 0..204; the one it latched on is the safe command's
    assert trip.late_before == 10 + 5  # the sparse ones and the stall's first five
    assert trip.late_share_before() == 15 / 205
    # over the run, every step after the trip counts late too: the share the benchmark must not read
    assert sum(flags) / len(flags) > 9 * trip.late_share_before()


def test_untripped_the_late_share_before_is_the_whole_run() -> None:
    trip = DeadlineTrip(window_steps=10, max_late_share=0.5)
    assert trip.late_share_before() != trip.late_share_before()  # NaN before the first step
    flags = [k % 3 == 0 for k in range(300)]
    for k, late in enumerate(flags):
        trip.observe(k, late)
    assert not trip.tripped
    assert (trip.late_before, trip.steps_before) == (sum(flags), len(flags))
