"""Process tuning of the realtime loop: RIG_PROCESS_TUNING (SCHED_FIFO, nice, CPU affinity).

The text form and the launcher's presets are pure; applying them is checked in child processes
(so this test process keeps its own scheduling), both where the OS allows SCHED_FIFO and, with
the system calls made to refuse, where it does not. Two short realtime graphs check that the
launcher hands each node its tuning and nothing from the caller's environment. No timing
assertions: what the tuning buys is measured by benchmarks/bench_graph.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE, ProcessTuning


def run_child(code: str, tuning: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    base = dict(os.environ if env is None else env)
    base[PROCESS_TUNING_VARIABLE] = tuning
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=base, capture_output=True,
                          text=True, timeout=60, check=False)


def fifo_permitted() -> bool:
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, timeout=30).returncode == 0


# A child that starts a second thread first (as the DDS threads would be, were tuning applied
# late), tunes itself and prints the policy, priority and nice value of every thread.
THREAD_REPORT = """
    import os, threading
    from rig_runtime.ros_runtime import tune_process
    stop = threading.Event()
    threading.Thread(target=stop.wait, daemon=True).start()
    print("IN_EFFECT", tune_process("child"))
    for tid in sorted(int(t) for t in os.listdir("/proc/self/task")):
        print("THREAD", os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority,
              os.getpriority(os.PRIO_PROCESS, tid), sorted(os.sched_getaffinity(tid)))
    stop.set()
"""


def thread_report(out: str) -> tuple[str, list[tuple[int, int, int, list[int]]]]:
    in_effect = next(line.split(" ", 1)[1] for line in out.splitlines() if line.startswith("IN_EFFECT"))
    threads = []
    for line in out.splitlines():
        if line.startswith("THREAD"):
            policy, priority, nice, cpus = line.split(" ", 4)[1:]
            threads.append((int(policy), int(priority), int(nice), eval(cpus)))  # noqa: S307 (own output)
    return in_effect, threads


# --- the text form ---

@pytest.mark.parametrize("text, expected", [
    ("", ProcessTuning()),
    ("fifo=50", ProcessTuning(fifo_priority=50)),
    (" nice = 10 ", ProcessTuning(nice=10)),
    ("fifo=1,cpus=1", ProcessTuning(fifo_priority=1, cpus=(1,))),
    ("nice=-5,cpus=0-2+5", ProcessTuning(nice=-5, cpus=(0, 1, 2, 5))),
    ("sched=idle", ProcessTuning(idle=True)),
    ("sched=idle,cpus=1", ProcessTuning(idle=True, cpus=(1,))),
    ("fifo=50,dds=52", ProcessTuning(fifo_priority=50, dds_fifo_priority=52)),
    ("fifo=50,gc=freeze", ProcessTuning(fifo_priority=50, gc_freeze=True)),
    ("fifo=50,wait=set", ProcessTuning(fifo_priority=50, wait_set=True)),
])
def test_tuning_text_parses_and_prints_back(text: str, expected: ProcessTuning) -> None:
    tuning = ProcessTuning.parse(text)
    assert tuning == expected
    assert ProcessTuning.parse(tuning.text()) == tuning
    assert tuning.empty == (text == "")


@pytest.mark.parametrize("text, reason", [
    ("fifo=0", "1..99"),
    ("fifo=100", "1..99"),
    ("fifo=high", "integer"),
    ("nice=20", "-20..19"),
    ("cpus=2-1", "bad range"),
    ("cpus=a", "like 1, 0-1"),
    ("fifo", "key=value"),
    ("nice=1,nice=2", "twice"),
    ("fifo=50,nice=5", "exclude"),
    ("sched=batch", "must be idle"),
    ("sched=idle,nice=5", "excludes fifo and nice"),
    ("fifo=10,sched=idle", "excludes fifo and nice"),
    ("rr=10", "unknown process tuning item"),
    ("dds=0", "1..99"),
    ("gc=off", "must be freeze"),
    ("wait=poll", "must be set"),
])
def test_tuning_text_is_rejected_with_the_reason(text: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        ProcessTuning.parse(text)


# --- applying it ---

STARTED_REPORT = """
    import gc, os, threading
    from rig_runtime.ros_runtime import apply_started_tuning
    stop = threading.Event()
    threading.Thread(target=stop.wait, daemon=True).start()  # stands for a DDS thread
    print("IN_EFFECT", apply_started_tuning("child"))
    print("FROZEN", gc.get_freeze_count() > 0)
    main = threading.main_thread().native_id
    for tid in sorted(int(t) for t in os.listdir("/proc/self/task")):
        print("THREAD", tid == main, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
    stop.set()
"""


def test_after_start_up_the_other_threads_get_the_dds_priority_and_gc_is_frozen() -> None:
    done = run_child(STARTED_REPORT, "dds=7,gc=freeze")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "FROZEN True" in lines
    threads = [line.split()[1:] for line in lines if line.startswith("THREAD")]
    main = [t for t in threads if t[0] == "True"]
    others = [t for t in threads if t[0] == "False"]
    assert len(main) == 1 and others
    assert main[0][1:] == [str(os.SCHED_OTHER), "0"]  # the Python thread keeps its own
    if fifo_permitted():
        assert "IN_EFFECT dds=7,gc=freeze" in lines
        assert all(t[1:] == [str(os.SCHED_FIFO), "7"] for t in others)
    else:
        assert "IN_EFFECT gc=freeze" in lines and "refused" in done.stderr


def test_a_refused_request_is_reported_and_the_process_runs_without_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rig_runtime import ros_runtime

    def refuse(*_args: Any) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(os, "sched_setaffinity", refuse)
    in_effect, refused = ros_runtime.apply_process_tuning(ProcessTuning(fifo_priority=50, cpus=(0,)))
    assert in_effect == "default"
    assert len(refused) == 2
    assert any("SCHED_FIFO priority 50 refused" in m and "CAP_SYS_NICE" in m for m in refused)
    monkeypatch.setattr(os, "setpriority", refuse)
    in_effect, refused = ros_runtime.apply_process_tuning(ProcessTuning(nice=-5))
    assert in_effect == "default" and "nice -5 refused" in refused[0]
    in_effect, refused = ros_runtime.apply_process_tuning(ProcessTuning(idle=True))
    assert in_effect == "default" and "SCHED_IDLE refused" in refused[0]


def test_nice_and_affinity_reach_every_thread_of_the_process() -> None:
    cpu = sorted(os.sched_getaffinity(0))[0]
    child = run_child(THREAD_REPORT, f"nice=7,cpus={cpu}")
    assert child.returncode == 0, child.stderr
    in_effect, threads = thread_report(child.stdout)
    assert in_effect == f"nice=7,cpus={cpu}"
    assert len(threads) >= 2
    assert all(nice == 7 and cpus == [cpu] for _policy, _priority, nice, cpus in threads), threads
    assert f"in effect: nice=7,cpus={cpu}" in child.stderr


def test_sched_idle_reaches_every_thread_of_the_process() -> None:
    """SCHED_IDLE needs no privileges: every thread has it."""
    child = run_child(THREAD_REPORT, "sched=idle")
    assert child.returncode == 0, child.stderr
    in_effect, threads = thread_report(child.stdout)
    assert in_effect == "sched=idle"
    assert len(threads) >= 2
    assert all(policy == os.SCHED_IDLE for policy, _prio, _nice, _cpus in threads), threads


def test_sched_fifo_reaches_every_thread_or_is_refused_with_a_message() -> None:
    child = run_child(THREAD_REPORT, "fifo=10")
    assert child.returncode == 0, child.stderr
    in_effect, threads = thread_report(child.stdout)
    if fifo_permitted():
        assert in_effect == "fifo=10"
        assert len(threads) >= 2
        assert all(p == os.SCHED_FIFO and prio == 10 for p, prio, _nice, _cpus in threads), threads
    else:
        assert in_effect == "default"
        assert "SCHED_FIFO priority 10 refused" in child.stderr
        assert all(p == os.SCHED_OTHER for p, _prio, _nice, _cpus in threads)


def test_a_node_with_an_invalid_tuning_exits_2_before_starting_ros(ros_env: dict[str, str]) -> None:
    env = dict(ros_env, **{PROCESS_TUNING_VARIABLE: "fifo=500"})
    node = subprocess.run([sys.executable, "-m", "quarter_car_plant.plant_node", "--ros-args"], env=env,
                          capture_output=True, text=True, timeout=60, check=False)
    assert node.returncode == 2
    assert PROCESS_TUNING_VARIABLE in node.stderr and "1..99" in node.stderr


# --- the launcher ---

def test_launcher_presets_and_mappings() -> None:
    from suspension_rig.cli import RigError
    from suspension_rig.run_plan import REALTIME_TUNING, resolve_tuning

    assert resolve_tuning(None) == {} and resolve_tuning("none") == {}
    realtime = resolve_tuning("realtime")
    assert realtime == REALTIME_TUNING
    # the critical pair is raised, the nodes off its critical path are lowered
    pair = [ProcessTuning.parse(realtime[node]) for node in ("plant_node", "controller_node")]
    assert all(t.fifo_priority == 50 and t.wait_set and t.gc_freeze for t in pair)
    # a starved road loses the run: SCHED_FIFO, above every ordinary process, far below the pair
    assert ProcessTuning.parse(realtime["road_node"]).fifo_priority == 10
    assert ProcessTuning.parse(realtime["recorder"]).nice == 10
    assert resolve_tuning({"road_node": " nice = 5 "}) == {"road_node": "nice=5"}
    with pytest.raises(RigError, match="preset"):
        resolve_tuning("fast")
    with pytest.raises(RigError, match="unknown node"):
        resolve_tuning({"plant": "nice=1"})
    with pytest.raises(RigError, match="controller_node"):
        resolve_tuning({"controller_node": "fifo=0"})


def realtime_overrides(steps: int) -> dict[str, Any]:
    # lateness is the machine's, not under test here: the verdict may not bite on it
    return {"rate_hz": 1000.0, "duration": steps / 1000.0, "plant_node.mode": "realtime",
            "road_node.profile": "flat", "controller_node.gain_set": "rig_1khz",
            "controller_node.compensation": "none",
            "plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
            "plant_node.road_timeout": 1.0}


@pytest.mark.ros
def test_realtime_graph_with_the_realtime_preset(ros_domain_id: int, tmp_path: Path) -> None:
    from suspension_rig.launcher import run_scenario

    steps = 300
    result = run_scenario("realtime_1khz_demo", domain_id=ros_domain_id, log_dir=tmp_path,
                          overrides=realtime_overrides(steps), process_tuning="realtime")
    summary = result.summary
    assert summary["status"] == "done" and summary["step"] == steps
    assert summary["process_tuning"] == ("fifo=50,wait=set,gc=freeze" if fifo_permitted()
                                         else "wait=set,gc=freeze")
    road_log = result.nodes["road_node"].log.read_text()
    road = "fifo=10" if fifo_permitted() else "default"
    assert f"process tuning fifo=10 requested, in effect: {road}" in road_log


@pytest.mark.ros
def test_the_launcher_gives_nodes_only_their_own_tuning(
    ros_domain_id: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from suspension_rig.launcher import run_scenario

    # an invalid value in the caller's environment would make every node exit 2 if it leaked
    monkeypatch.setenv(PROCESS_TUNING_VARIABLE, "bogus=1")
    result = run_scenario("realtime_1khz_demo", domain_id=ros_domain_id, log_dir=tmp_path,
                          overrides=realtime_overrides(100), process_tuning={"road_node": "nice=3"})
    assert result.ok and result.summary["status"] == "done"
    assert result.summary["process_tuning"] == "default"
    assert "in effect: nice=3" in result.nodes["road_node"].log.read_text()
    assert "process tuning" not in result.nodes["controller_node"].log.read_text()
