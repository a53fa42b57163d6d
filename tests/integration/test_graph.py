"""The node graph with real processes and real DDS: road, plant and controller via the launcher.

Every test has its own ROS_DOMAIN_ID (conftest ``ros_domain_id``), LOCALHOST discovery and a few
hundred sim milliseconds of work. An observer node in the test process subscribes to the plant's
and the controller's topics (the plant waits for it: ``startup_subscribers`` 3) and, where a
test needs it, changes parameters through the controller's parameter service while the graph
runs in a background thread.
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("suspension_interfaces.msg")


from graph_observer import (  # noqa: E402
    DURATION,
    PARAMETER_TEST_DURATION,
    RATE_HZ,
    WIDE_COMMAND_LIMIT,
    GraphThread,
    Observer,
    graph_overrides,
    offline,
    run_observed,
)
from quarter_car_plant.parameters import PlantParameters  # noqa: E402
from ros_env import clean_shared_memory  # noqa: E402
from suspension_rig.launcher import GraphRunError, run_scenario  # noqa: E402


# the road answering every state (the default) and following the state's sampled copy, the plant
# and controller taking their messages from the executor and from the loop's wait set
@pytest.mark.parametrize(("road_timing", "tuning"), [("on_state", None), ("sampled", "wait=set")])
def test_lockstep_graph_equals_the_offline_simulator_bit_for_bit(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path, road_timing: str, tuning: str | None
) -> None:
    overrides = graph_overrides(**{"controller_node.controller": "ii", "plant_node.alpha_scale": 1.05,
                                   "road_node.timing": road_timing})
    process_tuning = {"plant_node": tuning, "controller_node": tuning} if tuning else None
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides,
                                   process_tuning=process_tuning)
    try:
        assert graph.error is None, graph.error
        states = observer.state_array()
        reference = offline("ii", alpha_scale=1.05)
        assert states.shape == reference.states.shape
        worst = np.max(np.abs(states - reference.states) / (np.abs(reference.states) + 1e-300))
        assert np.array_equal(states, reference.states), f"largest relative state difference {worst:.3e}"
        commands = np.array([observer.statuses[k].command for k in range(len(reference.u) - 1)])
        assert np.array_equal(commands, reference.u[:-1])
        applied = np.array([observer.states[k].applied_command for k in range(1, len(reference.u))])
        assert np.array_equal(applied, reference.u_applied[:-1])
        assert not any(s.command_fallback for s in observer.states.values())
        summary = graph.result.summary
        assert summary["status"] == "done" and summary["fallback_steps"] == 0
        assert summary["rejected_commands"] == 0 and summary["road_missing_steps"] == 0
        # the body really moved: an all-zero trajectory would match trivially
        assert np.max(np.abs(states[:, 0])) > 1e-3
    finally:
        observer.close()


def test_two_lockstep_runs_are_bit_identical(rclpy_context: Any, ros_domain_id: int, tmp_path: Path) -> None:
    overrides = graph_overrides(**{"controller_node.controller": "adaptive_backstepping",
                                   "controller_node.theta_hat_scale": 1.1})
    runs = []
    for i in range(2):
        observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path / f"run{i}", overrides)
        try:
            assert graph.error is None, graph.error
            theta = [observer.statuses[k].theta_hat for k in sorted(observer.statuses)]
            runs.append((observer.state_array(), np.array(theta)))
        finally:
            observer.close()
    (states_a, theta_a), (states_b, theta_b) = runs
    assert np.array_equal(states_a, states_b)
    assert np.array_equal(theta_a, theta_b)
    assert theta_a[0] == pytest.approx(1.1 * PlantParameters().theta)  # the scaled initial estimate


def test_controller_switch_mid_run_is_bumpless_and_bounded(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    # after the bump (it ends at 0.12 s = step 240): the switch must not start a new excursion.
    # (A switch in the middle of the bump hands a law a transient it did not shape; bounded, but
    # not within one law's envelope.)
    switch_at = 300

    def switch(observer: Observer, graph: GraphThread) -> None:
        observer.spin_until(lambda: len(observer.states) > switch_at, 60.0, f"state {switch_at}")
        results = observer.set_parameters({"controller": "backstepping"})
        assert results[0].successful, results[0].reason

    # the paper's gains at 2 kHz ask for up to ~900 V (they need >= 2 kHz, docs/results/rate_study):
    # saturated at 1 V, the law switched to meets a state neither law alone would reach. The
    # handover is under test here, not the amplifier: widen it, here and in the envelope runs
    overrides = graph_overrides(**{"controller_node.controller": "ii", "duration": PARAMETER_TEST_DURATION,
                                   "plant_node.command_limit": WIDE_COMMAND_LIMIT})
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides, during=switch)
    try:
        assert graph.error is None, graph.error
        names = [observer.statuses[k].controller for k in sorted(observer.statuses)]
        first_new = names.index("backstepping")
        assert first_new > switch_at and set(names[:first_new]) == {"ii"} and set(names[first_new:]) == {
            "backstepping"}
        commands = np.array([observer.statuses[k].command for k in sorted(observer.statuses)])
        assert np.all(np.isfinite(commands))
        xb = np.array([observer.statuses[k].filter_state for k in sorted(observer.statuses)])
        # the filter state is handed over: no jump at the switch beyond its normal per-step change
        per_step = np.abs(np.diff(xb))
        assert per_step[first_new - 1] <= 10 * np.max(per_step[: first_new - 1]) + 1e-12
        states = observer.state_array()
        assert np.all(np.isfinite(states))
        # bounded: within the envelope of either law alone on this (sharp, 0.1 s) bump
        alone = [offline(law, duration=PARAMETER_TEST_DURATION, command_limit=WIDE_COMMAND_LIMIT)
                 for law in ("ii", "backstepping")]
        for column, what in ((0, "body position"), (2, "wheel position")):
            limit = 1.1 * max(np.max(np.abs(r.states[:, column])) for r in alone)
            assert np.max(np.abs(states[:, column])) <= limit, what
        travel_limit = 1.1 * max(np.max(np.abs(r.suspension_travel)) for r in alone)
        assert np.max(np.abs(states[:, 0] - states[:, 2])) <= travel_limit
        assert not any(s.command_fallback for s in observer.states.values())
    finally:
        observer.close()


def test_live_switch_to_a_plugin_law_and_back(rclpy_context: Any, ros_domain_id: int, tmp_path: Path) -> None:
    # skyhook comes from suspension_baselines, a separate package found through its entry point:
    # the node declares it and its gains like a built-in, and switches to it and back bumplessly
    to_plugin, back = 300, 600

    def switch(observer: Observer, graph: GraphThread) -> None:
        observer.spin_until(lambda: len(observer.states) > to_plugin, 60.0, f"state {to_plugin}")
        results = observer.set_parameters({"controller": "skyhook", "skyhook.c_sky": 1200.0})
        assert all(r.successful for r in results), [r.reason for r in results]
        observer.spin_until(lambda: len(observer.states) > back, 60.0, f"state {back}")
        results = observer.set_parameters({"controller": "ii"})
        assert results[0].successful, results[0].reason

    overrides = graph_overrides(**{"controller_node.controller": "ii", "duration": PARAMETER_TEST_DURATION,
                                   "plant_node.command_limit": WIDE_COMMAND_LIMIT})
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides, during=switch)
    try:
        assert graph.error is None, graph.error
        names = [observer.statuses[k].controller for k in sorted(observer.statuses)]
        first_plugin = names.index("skyhook")
        first_back = first_plugin + names[first_plugin:].index("ii")
        assert first_plugin > to_plugin and first_back > back
        assert set(names[:first_plugin]) == {"ii"} and set(names[first_plugin:first_back]) == {"skyhook"}
        assert set(names[first_back:]) == {"ii"} and len(names) > first_back + 50
        statuses = [observer.statuses[k] for k in sorted(observer.statuses)]
        assert list(statuses[first_plugin].error_names) == ["e_pressure", "e_spool"]
        commands = np.array([s.command for s in statuses])
        assert np.all(np.isfinite(commands))
        # the plugin really commanded the valve (not the running law's, not zero)
        assert np.any(commands[first_plugin:first_back] != 0.0)
        states = observer.state_array()
        assert np.all(np.isfinite(states))
        # bounded: within the envelope of the two laws alone on this bump, with some room
        alone = [offline(law, duration=PARAMETER_TEST_DURATION, command_limit=WIDE_COMMAND_LIMIT)
                 for law in ("ii", "skyhook")]
        travel_limit = 1.5 * max(np.max(np.abs(r.suspension_travel)) for r in alone)
        assert np.max(np.abs(states[:, 0] - states[:, 2])) <= travel_limit
        assert not any(s.command_fallback for s in observer.states.values())
    finally:
        observer.close()


def test_rejected_parameters_leave_the_running_controller_untouched(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    replies: dict[str, Any] = {}

    def try_bad_values(observer: Observer, graph: GraphThread) -> None:
        observer.spin_until(lambda: len(observer.states) > 50, 60.0, "state 50")
        replies["gain"] = observer.set_parameters({"ii.p1": -5.0})[0]
        replies["law"] = observer.set_parameters({"controller": "no_such_law"})[0]
        replies["type"] = observer.set_parameters({"ii.p2": "fast"})[0]
        replies["read_only"] = observer.set_parameters({"gain_set": "rig_1khz"})[0]
        replies["after"] = observer.get_parameters(["ii.p1", "controller", "gain_set"])

    overrides = graph_overrides(**{"controller_node.controller": "ii", "duration": PARAMETER_TEST_DURATION})
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides, during=try_bad_values)
    try:
        assert graph.error is None, graph.error
        assert not replies["gain"].successful and "p1" in replies["gain"].reason
        assert not replies["law"].successful and "no_such_law" in replies["law"].reason
        assert not replies["type"].successful
        assert not replies["read_only"].successful
        assert replies["after"] == [1200.0, "ii", "paper"]
        # untouched means untouched: the whole run is still the offline simulator's, bit for bit
        reference = offline("ii", duration=PARAMETER_TEST_DURATION)
        assert np.array_equal(observer.state_array(), reference.states)
    finally:
        observer.close()


def test_nan_command_never_reaches_the_integrator_and_the_plant_says_so(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    nan_step = 60
    overrides = graph_overrides(**{"controller_node.controller": "ii",
                                   "controller_node.test_nan_command_step": nan_step,
                                   "plant_node.fallback_command": "zero",
                                   # the scenario injects one fault, so one fallback step is allowed
                                   "plant_node.verdict.max_fallback_steps": 1})
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides)
    try:
        assert graph.error is None, graph.error
        assert math.isnan(observer.statuses[nan_step].command)  # it was sent
        flagged = [k for k, s in observer.states.items() if s.command_fallback]
        assert flagged == [nan_step + 1]  # the state after the step that used the fallback
        assert observer.states[nan_step + 1].applied_command == 0.0
        assert all(math.isfinite(s.applied_command) for s in observer.states.values())
        assert np.all(np.isfinite(observer.state_array()))
        assert observer.timings[nan_step + 1].rejected_commands == 1
        summary = graph.result.summary
        assert summary["rejected_commands"] == 1 and summary["fallback_steps"] == 1
        assert summary["verdict"]["valid"]
        log = (tmp_path / "logs" / "plant_node.log").read_text()
        assert f"non-finite command nan for step {nan_step}" in log
        # before the NaN the run is the offline one; after it, it is not
        reference = offline("ii")
        states = observer.state_array()
        assert np.array_equal(states[: nan_step + 1], reference.states[: nan_step + 1])
        assert not np.array_equal(states[nan_step + 1], reference.states[nan_step + 1])
    finally:
        observer.close()


def test_killed_controller_leaves_the_plant_on_its_fallback_and_the_launcher_reports_it(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    kill_at = 80

    def kill_controller(observer: Observer, graph: GraphThread) -> None:
        observer.spin_until(lambda: len(observer.states) > kill_at, 60.0, f"state {kill_at}")
        os.kill(graph.pid_of("controller_node"), signal.SIGKILL)

    overrides = graph_overrides(**{"controller_node.controller": "ii", "plant_node.command_timeout": 0.2})
    try:
        observer, graph = run_observed(
            rclpy_context, ros_domain_id, tmp_path, overrides, during=kill_controller
        )
    finally:
        clean_shared_memory()
    try:
        assert isinstance(graph.error, GraphRunError), graph.error
        assert "controller_node exited with code -9" in str(graph.error)
        result = graph.error.result
        # the plant ran to the end on its fallback and calls the run invalid (exit 6), naming why
        assert result.nodes["plant_node"].returncode == 6
        assert result.summary["status"] == "done" and not result.summary["verdict"]["valid"]
        assert any("fallback" in r for r in result.summary["verdict"]["reasons"])
        assert not result.verdict["valid"]
        steps = round(DURATION * RATE_HZ)
        assert result.summary["step"] == steps
        assert result.summary["fallback_steps"] > 0
        assert len(observer.states) == steps + 1
        assert observer.states[steps].command_fallback  # still on the fallback at the end
        assert np.all(np.isfinite(observer.state_array()))
        assert "controller lost" in (tmp_path / "logs" / "plant_node.log").read_text()
    finally:
        observer.close()


def test_a_node_that_fails_at_startup_stops_the_run_with_its_name(ros_domain_id: int, tmp_path: Path) -> None:
    # passes the parameter table, fails in the profile's own check: the road node exits 2
    bad_road = {"road_node.profile": "iso8608", "road_node.iso8608.min_spatial_frequency": 5.0,
                "road_node.iso8608.max_spatial_frequency": 1.0}
    started = time.monotonic()
    with pytest.raises(GraphRunError, match=r"road_node exited with code 2") as info:
        run_scenario("paper_case1_nominal", domain_id=ros_domain_id, log_dir=tmp_path,
                     overrides={"duration": 0.05, **bad_road})
    assert "min_spatial_frequency" in str(info.value)
    assert time.monotonic() - started < 30  # not the plant's 30 s startup timeout
    assert all(code is not None for code in info.value.result.returncodes.values())


def test_realtime_mode_runs_to_the_end_and_accounts_for_every_step(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    # no timing assertions (the machine is shared): only that the mode runs, stops after its
    # duration and that its counters add up. A flat road keeps the loop at rest whatever is late.
    steps = 300
    overrides = graph_overrides(**{
        "rate_hz": 1000.0, "duration": steps / 1000.0, "plant_node.mode": "realtime",
        "road_node.profile": "flat", "controller_node.gain_set": "rig_1khz",
        # lateness is the machine's, not under test here: the verdict may not bite on it
        "plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
        "plant_node.road_timeout": 1.0,
    })
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides)
    try:
        assert graph.error is None, graph.error
        summary = graph.result.summary
        assert summary["status"] == "done" and summary["step"] == steps
        assert sorted(observer.states) == list(range(steps + 1))
        timing = observer.timings
        assert {t.mode for t in timing.values()} == {"realtime"}
        assert all(t.nominal_period == 1e-3 for t in timing.values())
        last = timing[max(timing)]
        assert last.late_commands == summary["late_commands"]
        # realtime is pipelined by default: the first d steps run on the initial command, a late
        # step has no latency, every other step got its command (the answer to state k - d) in time
        assert {t.timing for t in timing.values()} == {"pipelined"}
        d = last.pipeline_steps
        assert d == 1
        in_time = [k for k, t in timing.items() if math.isfinite(t.command_latency)]
        assert len(in_time) + summary["late_commands"] + d == steps
        flagged = sum(observer.states[k + 1].command_fallback for k in range(steps))
        assert flagged == summary["fallback_steps"] >= summary["late_commands"]
    finally:
        observer.close()
