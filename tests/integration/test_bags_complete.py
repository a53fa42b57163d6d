"""Complete bags: 20 consecutive recorded runs hold every sample from step 0 on every topic, and two
lockstep runs of one scenario hold the same messages.

Real processes over DDS (the launcher starts road, plant, controller and recorder); the bags are
read back with mcap-ros2-support, an independent reader that decodes by the schemas in the file.
Before the fix, 2 of 20 such runs lacked their first /road samples (steps 0-610 in one) while the
plant reported none missing: the recorder had not matched /road yet when the road node sent them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from suspension_bags.fingerprint import content_difference
from suspension_rig.launcher import run_scenario

RUNS = 20
RATE_HZ = 1000.0
STEPS = 60
# per topic: the field that numbers the step, and the steps it must hold (the plant publishes
# state N, the controller answers 0..N, the road is sent ahead at least to N)
STEP_FIELDS = {
    "/plant/state": "step",
    "/plant/timing": "step",
    "/road": "step",
    "/controller/command": "state_step",
    "/controller/status": "state_step",
}
OVERRIDES = {
    "rate_hz": RATE_HZ,
    "duration": STEPS / RATE_HZ,
    "controller_node.controller": "ii",
    "controller_node.gain_set": "rig_1khz",
    # the bump starts at once, so the first samples carry the disturbance a lost sample would hide
    "road_node.bump.start": 0.0,
    "road_node.bump.duration": 0.05,
}


def decoded_steps(bag: Path) -> dict[str, list[int]]:
    """topic -> the step numbers of its messages, in log-time order (mcap-ros2-support)."""
    steps: dict[str, list[int]] = {}
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=True):
            field = STEP_FIELDS.get(channel.topic)
            if field is not None:
                steps.setdefault(channel.topic, []).append(int(getattr(decoded, field)))
            elif channel.topic == "/clock":
                steps.setdefault("/clock", []).append(round(decoded.clock.sec * RATE_HZ
                                                            + decoded.clock.nanosec * RATE_HZ * 1e-9))
            elif channel.topic == "/rig/verdict":
                steps.setdefault("/rig/verdict", []).append(int(decoded.steps) if decoded.valid else -1)
    return steps


@pytest.fixture(scope="module")
def recorded_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, Any]]:
    from conftest import _allocator  # the module-scoped runs need one domain for all of them

    assert _allocator is not None
    domain_id = _allocator.acquire()
    root = tmp_path_factory.mktemp("complete_bags")
    runs = []
    try:
        for index in range(RUNS):
            bag = root / f"run{index:02d}"
            result = run_scenario("paper_case1_nominal", domain_id=domain_id, record_dir=bag,
                                  overrides=OVERRIDES, log_dir=root / f"logs{index:02d}")
            runs.append((bag, result))
    finally:
        _allocator.release(domain_id)
    return runs


def test_twenty_consecutive_recorded_runs_hold_every_sample_from_step_zero(
    recorded_runs: list[tuple[Path, Any]],
) -> None:
    expected = list(range(STEPS + 1))
    incomplete = []
    for bag, result in recorded_runs:
        assert result.verdict["valid"], (bag, result.verdict)
        steps = decoded_steps(bag)
        for topic in (*STEP_FIELDS, "/clock"):
            got = sorted(set(steps.get(topic, [])))
            if topic == "/road":
                got = [k for k in got if k <= STEPS]  # sent ahead past the end: not asked for
            if got != expected:
                missing = sorted(set(expected) - set(got))
                incomplete.append(f"{bag.name} {topic}: {len(missing)} missing, first {missing[:10]}")
        assert steps.get("/rig/verdict") == [STEPS], f"{bag.name}: verdict {steps.get('/rig/verdict')}"
    assert not incomplete, "\n".join(incomplete)


def test_two_lockstep_runs_of_one_scenario_give_bags_with_the_same_messages(
    recorded_runs: list[tuple[Path, Any]],
) -> None:
    (first, _), (second, _) = recorded_runs[:2]
    assert content_difference(first, second) == ""
    # and with the independent reader: the same states, commands and road, step by step. A state
    # the plant re-sent (no answer within resend_interval: a stall of the loaded machine, seen at
    # load 6 on 2 cores) is answered again, so a step can appear twice in a row on the wire; the
    # fingerprint above counts such a repeat once, and so does this comparison
    a, b = decoded_steps(first), decoded_steps(second)
    assert {t: _without_repeats(s) for t, s in a.items()} == {t: _without_repeats(s) for t, s in b.items()}


def _without_repeats(steps: list[int]) -> list[int]:
    return [k for i, k in enumerate(steps) if i == 0 or steps[i - 1] != k]


def test_the_verdict_is_in_every_bag(recorded_runs: list[tuple[Path, Any]]) -> None:
    for bag, result in recorded_runs:
        text = (bag / "metadata.yaml").read_text()
        assert "rig.verdict: valid" in text and f"rig.run_id: {result.run_id}" in text
