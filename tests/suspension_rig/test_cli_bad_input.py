"""Bad input on the command line: one line on stderr, exit 2, before anything runs or allocates.

Most cases call the parser, validation and destination functions or ``cli.main`` in-process
(fast, and nothing starts: a case that got past its check would start a run and fail the time
budget or leave a bag); a few go through ``./rig``'s real entry point as a subprocess.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from suspension_rig import cli, destinations
from suspension_rig import scenario as sc
from suspension_rig.assignments import (
    AssignmentError,
    parse_assignment,
    parse_assignments,
    parse_value,
)
from suspension_sim import simulator

REPO = Path(__file__).resolve().parents[2]


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """cli.main in-process; argparse errors exit through SystemExit, caught here."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    return code, err


def assert_one_line(code: int, err: str, *needles: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]


# ---------------------------------------------------------------------------------------------
# the one value parser


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1e9", 1e9),
        ("1.5E-3", 1.5e-3),
        (".5", 0.5),
        ("-2e+3", -2000.0),
        ("5.", 5.0),
        ("12", 12),
        ("-3", -3),
        ("0x1f", 31),
        ("true", True),
        ("False", False),
        ("yes", "yes"),  # YAML 1.1 would make these booleans
        ("on", "on"),
        ("'1e9'", "1e9"),  # quoted: a string
        ('"true"', "true"),
        ("lockstep", "lockstep"),
        ("  realtime ", "realtime"),
        ("[0.0, 1e-3, 2]", [0.0, 1e-3, 2]),
        ("[]", []),
        ("[a, b]", ["a", "b"]),
        ("", None),
        ("null", None),
    ],
)
def test_parse_value_reads_yaml_1_2_scalars(text: str, value: object) -> None:
    got = parse_value(text)
    assert got == value and type(got) is type(value)


def test_parse_value_reads_inf_and_nan_as_floats_for_validation_to_refuse() -> None:
    assert parse_value("inf") == math.inf and parse_value("-.inf") == -math.inf
    assert math.isnan(parse_value("nan")) and math.isnan(parse_value(".NaN"))


@pytest.mark.parametrize("text", ["[1, 2", "1, 2]", "[[1], 2]", "[1,,2]", "{a: 1}"])
def test_parse_value_refuses_malformed_lists_and_mappings(text: str) -> None:
    with pytest.raises(AssignmentError):
        parse_value(text)


def test_assignments_need_a_name_and_refuse_repeats() -> None:
    assert parse_assignment("plant_node.rate_hz=1e9") == ("plant_node.rate_hz", 1e9)
    assert parse_assignment("x=a=b") == ("x", "a=b")  # only the first = splits
    for bad in ("novalue", "=3", " =3", "a b=1"):
        with pytest.raises(AssignmentError):
            parse_assignment(bad, "--gain")
    with pytest.raises(AssignmentError, match="given twice"):
        parse_assignments(["p1=1", "p1=2"], "--gain")


def test_set_reads_scientific_notation_as_a_number() -> None:
    # the reported case: 1e9 was the string '1e9' ("must be float, got '1e9'")
    base = sc.resolve("paper_case1_nominal")
    p1 = base.with_overrides(["controller_node.ii.p1=1.2e3"]).effective(sc.CONTROLLER_NODE)["ii.p1"]
    assert p1 == 1200.0 and isinstance(p1, float)
    with pytest.raises(sc.ScenarioError, match=r"rate_hz must be <= 1e\+06, got 1000000000.0"):
        base.with_overrides(["plant_node.rate_hz=1e9"])
    with pytest.raises(sc.ScenarioError, match="alpha_scale must be finite, got nan"):
        base.with_overrides(["plant_node.alpha_scale=nan"])
    with pytest.raises(sc.ScenarioError, match="unknown node 'plant_nod'"):
        base.with_overrides(["plant_nod.alpha_scale=1.0"])
    with pytest.raises(sc.ScenarioError, match="initial_state needs 6 values"):
        base.with_overrides(["plant_node.initial_state=[1, 2]"])
    with pytest.raises(sc.ScenarioError, match="use_sim_time must be true or false"):
        base.with_overrides(["use_sim_time=yes"])


# ---------------------------------------------------------------------------------------------
# scenario files


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\xff\xfe plant_node: 1", "not a text scenario file"),
        (b"a: [1\n", "not valid YAML at line 2"),
        (b"- 1\n- 2\n", "must be a YAML mapping"),
        (b"plant_node: 3\n", "must hold exactly one key, ros__parameters"),
        (b"", "the scenario file is empty"),
        (b"a: &a [1, 1, 1]\nb: &b [*a, *a, *a]\nc: [*b, *b, *b]\n", "aliases (*name) are not allowed"),
        (b"# padding\n" * 120000, "not a scenario"),
    ],
)
def test_unreadable_or_wrong_scenario_files_are_one_line(
    tmp_path: Path, content: bytes, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes(content)
    with pytest.raises(sc.ScenarioError, match=re.escape(message)):
        sc.load(path)
    for verb in (["graph", "show", str(path)], ["graph", "run", str(path)]):
        code, err = run_main(verb, capsys)
        assert_one_line(code, err, message)


def test_a_directory_or_a_device_as_scenario_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(sc.ScenarioError, match="is a directory"):
        sc.resolve(tmp_path)
    with pytest.raises(sc.ScenarioError, match="not a regular file"):
        sc.resolve("/dev/zero")  # would be read forever


# ---------------------------------------------------------------------------------------------
# graph run: everything checked before the first node starts


def test_unknown_controller_is_refused_before_anything_starts(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_main(["graph", "run", "paper_case1_nominal", "--controller", "nosuch"], capsys)
    assert_one_line(code, err, "rig graph run: error: --controller nosuch", "controller must be one of")


def test_an_external_controller_is_not_looked_for_on_an_auto_domain(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, err = run_main(["graph", "run", "paper_case1_nominal", "--controller", "external",
                          "--domain-id", "auto"], capsys)
    assert code == 2 and "error: an external controller runs on a domain of its own choosing" in err
    code, err = run_main(["check-controller", "--domain-id", "auto"], capsys)
    assert_one_line(code, err, "rig check-controller: error: --domain-id auto", "give it")


@pytest.mark.parametrize(("argv", "message"), [
    (["--duration", "0.1"], "--duration must be in 0.2..60 s, got 0.1"),
    (["--max-late-share", "2"], "--max-late-share must be in 0..1, got 2"),
    (["--reference", "nosuch"], "--reference nosuch: unknown law; known:"),
])
def test_check_controller_refuses_bad_options_before_it_joins_a_domain(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    code, err = run_main(["check-controller", "--domain-id", "5", *argv], capsys)
    assert_one_line(code, err, "rig check-controller: error: ", message)


@pytest.mark.parametrize("content", ["metadata.yaml", "run_0.mcap", "notes.txt"])
def test_record_into_an_existing_bag_or_nonempty_dir_is_refused(
    tmp_path: Path, content: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bags" / "paper_case1_nominal" / "ii"
    bag.mkdir(parents=True)
    (bag / content).write_text("x")
    problem = destinations.bag_destination_problem(bag)
    assert problem and str(bag) in problem
    code, err = run_main(
        ["graph", "run", "paper_case1_nominal", "--controller", "ii", "--record", str(tmp_path / "bags")],
        capsys,
    )
    assert_one_line(code, err, str(bag))


@pytest.mark.parametrize("content", ["metadata.yaml", "old_bag_0.mcap"])  # a bag, or one killed early
@pytest.mark.parametrize("inside", [False, True])
def test_record_into_a_directory_inside_a_bag_is_refused_before_any_node_starts(
    tmp_path: Path, content: str, inside: bool, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from suspension_rig import launcher

    def no_start(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("a node was started")

    monkeypatch.setattr(launcher, "run", no_start)
    old_bag = tmp_path / "old_bag"
    old_bag.mkdir()
    (old_bag / content).write_text("x")
    record = old_bag / "sub" if inside else old_bag  # --record OLD_BAG or a new folder in it
    argv = ["graph", "run", "paper_case1_nominal", "--controller", "ii", "--record", str(record)]
    code, err = run_main(argv, capsys)
    assert_one_line(code, err, f"inside the bag {old_bag}")
    assert sorted(p.name for p in old_bag.iterdir()) == [content]  # nothing was created in it
    code, err = run_main(["record", "-o", str(record / "new")], capsys)
    assert_one_line(code, err, "--output", f"inside the bag {old_bag}")
    assert destinations.bag_destination_problem(tmp_path / "elsewhere" / "bag") is None


def test_a_loose_recording_does_not_make_its_folder_a_bag(tmp_path: Path) -> None:
    """A folder holding someone's run.mcap is not a bag: a new bag may go beside it."""
    (tmp_path / "run.mcap").write_text("x")
    (tmp_path / "notes_a.mcap").write_text("x")
    assert destinations.bag_destination_problem(tmp_path / "new" / "bag") is None
    (tmp_path / f"{tmp_path.name}_3.mcap").write_text("x")  # as a recorder names a bag's files
    assert "inside the bag" in (destinations.bag_destination_problem(tmp_path / "new" / "bag") or "")


def test_record_destinations_that_cannot_be_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert "is a file, not a directory" in destinations.bag_destination_problem(blocker / "bag")
    assert "exists and is not a directory" in destinations.bag_destination_problem(blocker)
    assert destinations.bag_destination_problem(tmp_path / "new" / "bag") is None
    empty = tmp_path / "empty"
    empty.mkdir()
    assert destinations.bag_destination_problem(empty) is None
    for option in ("--record", "--log-dir"):
        code, err = run_main(["graph", "run", "paper_case1_nominal", option, str(blocker)], capsys)
        assert_one_line(code, err, option, "not a directory")
    # /proc takes no new directory even for root: found by creating the parents before any node
    code, err = run_main(["graph", "run", "paper_case1_nominal", "--record", "/proc/rig-no-such-dir"], capsys)
    assert_one_line(code, err, "cannot create")


def test_record_verb_checks_its_destination_and_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x")
    cases = [
        (["record", "-o", str(bag)], "already holds a bag"),
        (["record", "--custom-data", "novalue"], "must look like key=value"),
        (["record", "--custom-data", "a=1", "a=2"], "given twice"),
        (["record", "--chunk-size", "10"], "at least 1024"),
        (["record", "--flush-period", "nan"], "finite time"),
    ]
    for argv, message in cases:
        code, err = run_main(argv, capsys)
        assert_one_line(code, err, message)


def test_a_failed_or_interrupted_run_names_its_kept_log_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from suspension_rig import launcher, run_result

    kept = tmp_path / "rig-paper_case1_nominal-abcd"
    result = run_result.GraphRunResult("paper_case1_nominal", "ii", "lockstep", 1, kept / "p.yaml", kept,
                                       None)
    result.failures.append("controller_node exited with code 1\nTraceback ...")
    with pytest.raises(run_result.GraphRunError) as failed:
        run_result.raise_for_outcome(result)
    assert str(failed.value).splitlines()[0].endswith(f"(logs kept in {kept})")

    def fail(*_args: object, **_kwargs: object) -> None:
        raise failed.value

    monkeypatch.setattr(launcher, "run", fail)
    code, err = run_main(["graph", "run", "paper_case1_nominal", "--controller", "ii", "--quiet"], capsys)
    lines = err.strip().splitlines()
    assert code == 1 and lines[-1] == f"rig graph run: error: 1 of 1 runs failed: ii (logs in {kept})"

    def interrupt(*_args: object, **_kwargs: object) -> None:
        raise KeyboardInterrupt(f"logs kept in {kept}")  # as the launcher says

    monkeypatch.setattr(launcher, "run", interrupt)
    code, err = run_main(["graph", "run", "paper_case1_nominal", "--controller", "ii", "--quiet"], capsys)
    assert code == 130
    last = err.strip().splitlines()[-1]
    assert last == f"rig graph run: interrupted: logs kept in {kept}"


def test_the_log_dir_help_says_where_logs_go(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["graph", "run", "--help"])
    text = "".join(capsys.readouterr().out.split())  # argparse wraps lines, even at a hyphen
    for said in ("ROS logs (ros/) in DIR/SCENARIO/LAW, always kept",
                 "default: /tmp/rig-SCENARIO-xxxx, removed after a valid run, kept and named after a failed"):
        assert "".join(said.split()) in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--domain-id", "999"], "must be in 0-232"),
        (["--domain-id", "x"], "integer 0-232 or auto"),
        (["--set", "plant_node.rate_hz=1e9"], "rate_hz must be <= 1e+06"),
        (["--set", "plant_node.nosuch=1"], "plant_node has no parameter 'nosuch'"),
        (["--set", "plant_node.substeps=1.5"], "substeps must be int"),
        (["--set", "rate_hz=1e6", "--set", "duration=100"], "over the limit"),
        (["--controller", "ii", "--controller", "ii", "--record", "{tmp}/b"], "given twice"),
    ],
)
def test_graph_run_refuses_bad_options_in_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, err = run_main(["graph", "run", "paper_case1_nominal", *argv], capsys)
    assert_one_line(code, err, message)


# ---------------------------------------------------------------------------------------------
# the memory guard


def _peak_per_sample(run, short: int, long: int) -> float:  # noqa: ANN001 (a callable of n)
    """Peak bytes per sample from two run lengths: what does not grow with n (imports, the
    law's generated code, caches) cancels. Each run is first made once untraced."""
    run(short)
    peaks = []
    for n in (short, long):
        tracemalloc.start()
        run(n)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    return (peaks[1] - peaks[0]) / (long - short)


@pytest.mark.parametrize("law", ["passive", "adaptive_ii"])  # the fewest and the most internal series
def test_memory_estimate_bounds_what_simulate_really_allocates(law: str) -> None:
    from quarter_car_plant.parameters import PlantParameters
    from suspension_controllers.registry import make_controller

    controller = make_controller(law, PlantParameters())

    def run(n: int) -> None:
        simulator.simulate(controller, duration=n / 10000.0, rate_hz=10000.0, substeps=1)

    measured = _peak_per_sample(run, 200, 1000)
    estimate = simulator.run_memory_bytes(1)
    assert measured <= estimate <= 2.5 * measured, (law, measured, estimate)


def test_memory_estimate_bounds_what_a_batch_really_allocates() -> None:
    from quarter_car_plant.parameters import PlantParameters
    from suspension_controllers.registry import make_controller
    from suspension_sim.batch import alpha_variations, simulate_batch

    members = 12
    controller = make_controller("ii", PlantParameters())
    plants = alpha_variations([1.0 + 0.01 * i for i in range(members)])

    def run(n: int) -> None:
        simulate_batch(controller, plant_params=plants, duration=n / 20000.0, rate_hz=20000.0, substeps=1,
                       kernel="numpy")

    measured = _peak_per_sample(run, 100, 400)
    estimate = simulator.run_memory_bytes(1, members)
    assert measured <= estimate <= 2.5 * measured, (measured, estimate)


def test_memory_guard_refuses_before_allocating(monkeypatch: pytest.MonkeyPatch) -> None:
    from suspension_controllers.registry import make_controller

    tracemalloc.start()
    with pytest.raises(simulator.MemoryLimitError, match=r"5e\+08 samples .* over the limit of 4 GiB"):
        simulator.simulate(make_controller("ii"), rate_hz=1e9, duration=0.5)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 50e6  # refused before the 4 GB time axis
    monkeypatch.setenv(simulator.MEMORY_LIMIT_VARIABLE, "1")  # 1 MiB: 3001 samples no longer fit
    with pytest.raises(simulator.MemoryLimitError, match="over the limit"):
        simulator.check_run_memory(3.0, 1000.0)
    monkeypatch.setenv(simulator.MEMORY_LIMIT_VARIABLE, "lots")
    with pytest.raises(simulator.MemoryLimitError, match="positive number of MiB"):
        simulator.check_run_memory(3.0, 1000.0)
    monkeypatch.delenv(simulator.MEMORY_LIMIT_VARIABLE)
    simulator.check_run_memory(3.0, 20000.0, members=10)  # the sweep's default fits


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--rate-hz", "1e9", "--duration", "0.5"], "over the limit"),
        (["paper", "--rate-hz", "1e9", "--out", "{tmp}/p"], "over the limit"),
        (["rate-study", "--duration", "1e5", "--out", "{tmp}/r"], "over the limit"),
        (["sweep", "--points", "100000000", "--out", "{tmp}/s"], "100000001 plants"),
        (["sweep", "--duration", "1e4", "--out", "{tmp}/s"], "over the limit"),
    ],
)
def test_every_offline_verb_has_the_memory_guard(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, err = run_main(argv, capsys)
    assert_one_line(code, err, message)
    assert not any(tmp_path.iterdir())  # nothing written


# ---------------------------------------------------------------------------------------------
# offline verbs


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--plot", "x.txt"], "cannot write .txt"),
        (["simulate", "--plot", "noext"], "has no extension"),
        (["simulate", "--plot", "{tmp}"], "is a directory"),
        (["simulate", "--plot", "{file}/x.png"], "is a file, not a directory"),
        (["simulate", "--duration", "-1"], "--duration: must be a finite number > 0"),
        (["simulate", "--duration", "nan"], "finite number"),
        (["simulate", "--rate-hz", "inf"], "finite number"),
        (["simulate", "--rate-hz", "7.3"], "whole number of samples"),
        (["simulate", "--substeps", "0"], "must be >= 1"),
        (["simulate", "--substeps", "1000000000"], "must be <= 10000"),
        (["simulate", "--delay", "-1"], "must be >= 0"),
        (["simulate", "--delay", "100000", "--duration", "0.01"], "not shorter than the run"),
        (["simulate", "--gain", "p1"], "must look like name=value"),
        (["simulate", "--gain", "p1=1e400"], "must be finite"),
        (["simulate", "--gain", "p1=1", "--gain", "p1=2"], "given twice"),
        (["simulate", "--road-param", "nosuch=1"], "no parameter 'nosuch'"),
        (["simulate", "--controller", "nosuch"], "invalid choice"),
        (["simulate", "--model", "nosuch=1"], "unknown plant parameter"),
        (["simulate", "--model", "m_b=-5"], "must be > 0"),
        (["simulate", "--model", "m_b=abc"], "must be a number"),
        (["simulate", "--compensation", "magic"], "invalid choice"),
        (["simulate", "--road-estimate", "magic"], "invalid choice"),
        (["rate-study", "--delays", "-1", "--out", "{tmp}/r"], "must be >= 0"),
        (["rate-study", "--compensation", "magic", "--out", "{tmp}/r"], "invalid choice"),
        (["paper", "--out", "{file}"], "exists and is not a directory"),
        (["paper", "--rate-hz", "7.3", "--out", "{tmp}/p"], "whole number of samples"),
        (["rate-study", "--rates", "3", "--out", "{tmp}/r"], "must divide 20000"),
        (["sweep", "--rate-hz", "3", "--out", "{tmp}/s"], "must divide 20000"),
        (["sweep", "--min-scale", "2", "--max-scale", "1", "--out", "{tmp}/s"], "above --max-scale"),
        (["sweep", "--points", "0"], "must be >= 1"),
        # a run that ends before the bump has a zero reference: the ratios were a ZeroDivisionError
        (["compensation-study", "--duration", "0.4", "--out", "{tmp}/c"], "must reach the bump"),
    ],
)
def test_offline_verbs_refuse_bad_options_before_running(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{file}", str(blocker)) for a in argv]
    code, err = run_main(argv, capsys)
    assert_one_line(code, err, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing written


def test_a_supported_plot_format_still_works(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.svg"
    argv = ["simulate", "--duration", "0.6", "--rate-hz", "500", "--substeps", "2", "--plot", str(out)]
    code = cli.main(argv)
    assert code == 0 and out.stat().st_size > 1000


def test_report_override_uses_the_one_parser() -> None:
    from suspension_rig.cli import report as cli_report

    assert cli_report._report_overrides(["plant_node.rate_hz=1e9"]) == {"plant_node.rate_hz": 1e9}
    with pytest.raises(cli.RigError, match="not a list"):
        cli_report._report_overrides(["plant_node.initial_state=[1, 2"])
    with pytest.raises(cli.RigError, match="given twice"):
        cli_report._report_overrides(["duration=1.0", "duration=2.0"])


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--theta-true", "nan", "--theta-true: must be a finite number > 0, got nan"),
        ("--theta-true", "-5", "--theta-true: must be a finite number > 0, got -5"),
        ("--theta-true", "0", "--theta-true: must be a finite number > 0"),
        ("--settle-reference", "-1e9", "--settle-reference: must be a finite number >= 0, got -1e9"),
        ("--settle-reference", "inf", "--settle-reference: must be a finite number >= 0"),
    ],
)
def test_compare_refuses_non_physical_plant_facts(
    option: str, value: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["compare", str(tmp_path / "bag"), "--out", str(tmp_path / "out"), f"{option}={value}"]
    code, err = run_main(argv, capsys)
    assert_one_line(code, err, "rig compare: error: argument " + message)
    assert not (tmp_path / "out").exists()


def test_compare_reads_plant_facts_in_scientific_notation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["compare", str(tmp_path / "no_bag"), "--out", str(tmp_path / "out"),
            "--theta-true", "1.5e10", "--settle-reference", "0"]
    code, err = run_main(argv, capsys)
    assert_one_line(code, err, "no_bag does not exist")  # past the options: the bag is what is wrong


# ---------------------------------------------------------------------------------------------
# through the real entry point


def test_the_reported_cases_through_the_real_command_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\xff\xfe\x00 not utf-8")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cases = [
        (["graph", "run", "paper_case1_nominal", "--controller", "nosuch"], "controller must be one of"),
        (["graph", "run", str(bad)], "not a text scenario file"),
        (["simulate", "--plot", "x.txt"], "cannot write .txt"),
        (["simulate", "--rate-hz", "1e9", "--duration", "0.5"], "over the limit"),
        (["graph", "show", "paper_case1_nominal", "--set", "plant_node.rate_hz=1e9"], "rate_hz must be <="),
    ]
    for argv, message in cases:
        done = subprocess.run(
            [sys.executable, "-m", "suspension_rig.cli", *argv],
            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
        )
        assert_one_line(done.returncode, done.stderr, message)


# --- found by the bad-input sweep in files outside the first pass ---

def test_compare_and_report_refuse_a_file_as_output_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    in_the_way = tmp_path / "file"
    in_the_way.write_text("x")
    for argv in (["compare", str(tmp_path), "--out", str(in_the_way)],
                 ["report", "--compare-only", "--out", str(in_the_way)],
                 ["report", "--compare-only", "--bags", str(in_the_way)]):
        code, err = run_main(argv, capsys)
        assert code == 2 and "not a directory" in err and "Traceback" not in err, (argv, err)


def test_report_refuses_an_impossible_domain_id_before_running(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_main(["report", "--domain-id", "999"], capsys)
    assert code == 2 and "0-232" in err


def test_road_profiles_refuse_absurd_sizes() -> None:
    from road_profile.registry import make_profile

    for name, params in (("bump", {"amplitude": 1e9}), ("step", {"height": -3.0}),
                         ("sine", {"frequency": 1e6}), ("iso8608", {"speed": 1e300})):
        with pytest.raises(ValueError, match="must be <=|must be >="):
            make_profile(name, **params)
