"""suspension_bags.fingerprint: a rerun differs only in run ids, wall-clock fields and /plant/timing."""

from __future__ import annotations

from pathlib import Path

from rerun_bags import write_run
from suspension_bags.fingerprint import content_difference, same_deterministic_content


def test_same_deterministic_content_ignores_only_the_volatile_parts(tmp_path: Path) -> None:
    facts = {"scenario": "s", "theta_true": "1.5e10"}
    first = write_run(
        tmp_path / "a", "run-0123456789ab", 1e-5, custom={**facts, "run_wall_time": "1.0", "rig.run_id": "x"}
    )
    # another run id (the launcher's are all of one length), other compute times and timing, and a
    # state sent twice
    second = write_run(
        tmp_path / "b",
        "run-fedcba987654",
        7e-5,
        resend=(3,),
        custom={**facts, "run_wall_time": "2.5", "rig.run_id": "y"},
    )
    assert (first / "a_0.mcap").read_bytes() != (second / "b_0.mcap").read_bytes()
    assert content_difference(first, second) == "" and same_deterministic_content(first, second)

    moved = write_run(tmp_path / "c", "run-0123456789ab", 1e-5, position_change=1e-12, custom=facts)
    assert content_difference(first, moved).startswith("/plant/state: ")
    after_compute_time = write_run(tmp_path / "d", "run-0123456789ab", 1e-5, law_errors_at=4, custom=facts)
    assert content_difference(first, after_compute_time).startswith("/controller/status: ")
    other_plant = write_run(tmp_path / "e", "run-0123456789ab", 1e-5, custom={**facts, "theta_true": "2e10"})
    assert content_difference(first, other_plant) == "custom_data theta_true: '1.5e10' vs '2e10'"
    no_status = write_run(
        tmp_path / "f", "run-0123456789ab", 1e-5, custom=facts, without=("/controller/status",)
    )
    assert "only in the first: /controller/status" in content_difference(first, no_status)
    # /plant/timing is wall clock as a whole: a bag without it has the same deterministic content
    no_timing = write_run(tmp_path / "g", "run-aaaaaaaaaaaa", 1e-5, custom=facts, without=("/plant/timing",))
    assert same_deterministic_content(first, no_timing)
