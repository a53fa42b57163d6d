"""bench_graph's reporting and middleware_floor's loop messages, on synthetic figures (no ROS run,
no timing: the functions that turn a run's counters into the printed and written figures)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bench_graph = load("bench_graph")
middleware_floor = load("middleware_floor")


# --- the late share before a deadline-trip cut-off --------------------------------------------


def test_a_tripped_run_is_read_before_its_cut_off_from_the_plants_counters() -> None:
    # 60 000 steps, tripped at 9670 after 225 late ones: the rest all late (the controller is silent)
    summary = {"step": 60000, "late_commands": 225 + 50330, "tripped_at": 9670,
               "late_before_cut_off": 225, "steps_before_cut_off": 9670}
    cut = bench_graph.before_cut_off(summary)
    assert cut == {"tripped_at": 9670, "late": 225, "steps": 9670, "share": 225 / 9670}
    assert summary["late_commands"] / summary["step"] > 30 * cut["share"]  # what the run's share hides


def test_an_untripped_run_before_its_cut_off_is_the_whole_run() -> None:
    cut = bench_graph.before_cut_off({"step": 60000, "late_commands": 19, "tripped_at": None,
                                      "late_before_cut_off": 19, "steps_before_cut_off": 60000})
    assert cut["share"] == 19 / 60000 and cut["tripped_at"] is None
    # an older plant without the counters: exact only when it never tripped
    assert bench_graph.before_cut_off({"step": 100, "late_commands": 3})["share"] == 0.03
    assert bench_graph.before_cut_off({"step": 100, "late_commands": 90, "tripped_at": 50})["share"] is None


def realtime_entry(d: int, share: float, before: float | None, tripped_at: int | None,
                   loaded: int = 0) -> dict[str, Any]:
    return {"timing": "pipelined", "pipeline_steps": d, "tuning": "realtime", "variant": "",
            "compensation": "profile", "background_load": loaded, "seconds": 60.0, "steps": 60000,
            "late_share": share, "late_share_before_cut_off": before, "tripped_at": tripped_at,
            "diverged": False, "steal": 0.001, "hop_breakdown": None}


def synthetic_report() -> dict[str, Any]:
    return {
        "lockstep": [],
        "realtime": [realtime_entry(1, 0.843, 0.0233, 9670), realtime_entry(2, 0.0005, 0.0005, None)],
        "wakeup_floor": {"late_share_over_ms": {"0.5": 0.00712, "1": 0.00345}, "steal_share": 0.001},
        "middleware_floor": {"realtime": {"late_share": {"1": 0.039, "2": 0.0163}, "steal_share": 0.001}},
        "settings": {"scenario_compensation": "profile"},
    }


def by_name(targets: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {t["name"]: t for t in targets}


def test_targets_are_judged_over_the_run_with_the_share_before_the_cut_off_beside() -> None:
    t = by_name(bench_graph.judge_targets(synthetic_report()))
    os_d1 = t["realtime_d1_profile_quiet_late_share_vs_os_floor"]
    assert os_d1["limit"] == pytest.approx(3 * 0.00712)
    assert not os_d1["met"] and not os_d1["met_before_cut_off"]  # 2.33 % > 2.14 % either way
    assert os_d1["value_before_cut_off"] == 0.0233 and "before the cut-off at step 9670" in os_d1["shown"]
    mw_d1 = t["realtime_d1_profile_quiet_late_share_vs_middleware_floor"]
    assert mw_d1["limit"] == pytest.approx(1.5 * 0.039)
    assert not mw_d1["met"] and mw_d1["met_before_cut_off"]  # within 1.5x until the trip
    os_d2 = t["realtime_d2_profile_quiet_late_share_vs_os_floor"]
    assert os_d2["met"] and os_d2["tripped_at"] is None and "cut-off" not in os_d2["shown"]
    assert all(x["measured"] for x in t.values()
               if x["name"].startswith(("realtime_d1", "realtime_d2_profile_quiet")))


def test_every_target_is_listed_and_those_not_measured_say_what_would_measure_them() -> None:
    targets = bench_graph.judge_targets(synthetic_report())
    t = by_name(targets)
    assert len(t) == len(targets)  # each once
    missing = {name for name, x in t.items() if not x["measured"]}
    assert missing == {
        "lockstep_1khz_same_period_real_time_factor", "lockstep_1khz_same_period_pingpong_ratio",
        "lockstep_1khz_pipelined_real_time_factor", "lockstep_1khz_pipelined_pingpong_ratio",
        "lockstep_1khz_same_period_realtime_real_time_factor",
        "lockstep_1khz_same_period_realtime_pingpong_ratio",
        "lockstep_1khz_pipelined_realtime_real_time_factor",
        "lockstep_1khz_pipelined_realtime_pingpong_ratio",
        "realtime_d2_profile_loaded_no_divergence", "realtime_d2_profile_loaded_late_share",
        "main_job_realtime_valid"}
    for name in missing:
        assert not t[name]["met"] and not t[name]["conclusive"] and "not measured" in t[name]["shown"]
    assert "--background-loads 1" in t["realtime_d2_profile_loaded_late_share"]["shown"]
    assert "--lockstep-tunings realtime" in t["lockstep_1khz_pipelined_realtime_pingpong_ratio"]["shown"]


def test_lockstep_targets_are_judged_per_tuning_under_their_own_names() -> None:
    report = synthetic_report()
    report["lockstep"] = [
        {"rate_hz": 1000.0, "timing": "pipelined", "pipeline_steps": 1, "tuning": tuning,
         "real_time_factor": rtf, "pingpong_ratio": ratio}
        for tuning, rtf, ratio in (("none", 1.96, 0.67), ("realtime", 2.58, 0.88))]
    t = by_name(bench_graph.judge_targets(report))
    assert not t["lockstep_1khz_pipelined_pingpong_ratio"]["met"]
    assert t["lockstep_1khz_pipelined_realtime_pingpong_ratio"]["met"]
    assert "tuning realtime" in t["lockstep_1khz_pipelined_realtime_pingpong_ratio"]["description"]
    assert not t["lockstep_1khz_pipelined_realtime_real_time_factor"]["met"]  # 2.58 < 3


def test_the_floors_table_has_both_shares_and_their_ratios() -> None:
    rows = bench_graph.floors_table(synthetic_report())
    d1 = next(r for r in rows if r["pipeline_steps"] == 1)
    assert d1["rig_late_share"] == 0.843 and d1["rig_late_share_before_cut_off"] == 0.0233
    assert d1["rig_before_cut_off_over_middleware_floor"] == pytest.approx(0.0233 / 0.039)
    assert d1["rig_over_os_floor"] == pytest.approx(0.843 / 0.00712)
    assert d1["os_floor_late_share"] == 0.00712 and d1["middleware_floor_late_share"] == 0.039


def test_late_causes_are_listed_largest_first_without_zeros() -> None:
    text = bench_graph.late_causes_text({"late_cause": {"wake": 3, "state": 7, "law": 0, "unanswered": 1}})
    assert text == "state 7, wake 3, unanswered 1"
    assert bench_graph.late_causes_text(None) == ""


# --- middleware_floor's loop messages ---------------------------------------------------------


@pytest.mark.parametrize("kind", middleware_floor.MESSAGES)
def test_every_loop_message_carries_the_step_and_the_hop_stamps_exactly(kind: str) -> None:
    messages = middleware_floor.LoopMessages(kind)
    state = messages.state()
    messages.fill_state(state, 123456)
    assert messages.state_step(state) == 123456
    command = messages.command()
    taken = 9_007_199_254_000_001  # a CLOCK_MONOTONIC instant near 2^53 ns: exact in a float64 too
    messages.fill_command(command, state, taken)
    step, state_taken, law_done, sent = messages.command_fields(command)
    assert (step, state_taken) == (123456, taken)
    assert 0 < law_done <= sent  # stamped in order when it was filled


def test_the_stand_ins_are_fixed_size_and_the_rigs_messages_are_not() -> None:
    # Fast DDS shares data only for bounded types: no string, no unbounded sequence
    def unbounded(msg_type: Any) -> bool:
        types = msg_type.get_fields_and_field_types().values()
        return any(t == "string" or t.startswith("sequence<") or ("/" in t and unbounded_nested(t))
                   for t in types)

    def unbounded_nested(name: str) -> bool:
        import importlib

        pkg, _, cls = name.partition("/")
        return unbounded(getattr(importlib.import_module(f"{pkg}.msg"), cls))

    rig, bounded, small = (middleware_floor.LoopMessages(k) for k in ("rig", "bounded", "small"))
    assert unbounded(rig.state_type) and unbounded(rig.command_type)
    for m in (bounded, small):
        assert not unbounded(m.state_type) and not unbounded(m.command_type)


def test_a_candidate_is_parsed_or_refused_with_the_reason() -> None:
    defaults = {"tuning": "fifo=50", "take": "waitset", "message": "rig", "dma_latency_zero": False,
                "datasharing": False}
    name, kw = middleware_floor.parse_candidate(
        "ds:message=bounded;tuning=fifo=50,dds=51;cpu_dma_latency=0;datasharing=1", defaults)
    assert name == "ds" and kw == {"tuning": "fifo=50,dds=51", "take": "waitset", "message": "bounded",
                                   "dma_latency_zero": True, "datasharing": True}
    for bad, why in (("nameless", "expected NAME"), ("x:message=huge", "message must be"),
                     ("x:speed=1", "unknown key"), ("x:cpu_dma_latency=5", "held at 0"),
                     ("x:datasharing=yes", "0 or 1")):
        with pytest.raises(ValueError, match=why):
            middleware_floor.parse_candidate(bad, defaults)


def test_a_variant_takes_tunings_parameter_overrides_and_the_dma_latency() -> None:
    v = bench_graph.Variant.parse(
        "gc_road:plant_node=fifo=50,wait=set,gc=freeze;road_node=fifo=10;"
        "set:road_node.timing=sampled;cpu_dma_latency=0")
    assert v.name == "gc_road"
    assert v.tune == {"plant_node": "fifo=50,wait=set,gc=freeze", "road_node": "fifo=10"}
    assert v.overrides == ("road_node.timing=sampled",)
    assert v.dma_latency_zero
    for bad, why in (("nameless", "expected NAME"), ("x:set:timing=sampled", "set:NODE.PARAM=VALUE"),
                     ("x:set:road_node.timing", "set:NODE.PARAM=VALUE"), ("x:plant_node", "not NODE=TUNING"),
                     ("x:cpu_dma_latency=5", "held at 0")):
        with pytest.raises(bench_graph.BenchError, match=why):
            bench_graph.Variant.parse(bad)
