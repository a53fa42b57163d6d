"""Law plugins found through their entry points: the template package installed for real, broken
plugins reported in one line each, the built-ins unaffected.

The plugins are real distributions on a directory added to the import path (the template is
`pip install --target`ed there; the broken ones are a dist-info folder written by hand), found by
importlib.metadata like any installed package; nothing patches the registry. Each test puts the
directory on sys.path, reloads the registry, and takes both back afterwards.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from suspension_controllers.law_plugins import ENTRY_POINT_GROUP
from suspension_controllers.registry import BUILTIN_LAWS, CONTROLLERS, make_controller

REPO = Path(__file__).resolve().parents[2]
TEMPLATE = REPO / "templates" / "suspension_law_template"


def install_template(target: Path) -> Path:
    """pip install the template package into ``target`` (no deps: the rig's venv has them)."""
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(TEMPLATE)],
        check=True, capture_output=True, text=True, timeout=300,
    )
    return target


BROKEN_MODULE = '''
from dataclasses import dataclass
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import ControllerGains, gain
from suspension_controllers.policy_law import policy_law


@dataclass(frozen=True)
class NoGains(ControllerGains):
    pass


class WrongSignature(FilterlessController):
    name = "wrong_signature"
    error_names = ()
    gains_type = NoGains

    def evaluate(self, x):
        return LawEvaluation(0.0 * x[0], (), 0.0, None)


class NotFinite(FilterlessController):
    name = "not_finite"
    error_names = ()
    gains_type = NoGains

    def evaluate(self, x, xb, estimator, ops):
        return LawEvaluation(x[0] * 0.0 + float("nan"), (), estimator, None)


@dataclass(frozen=True)
class UnitlessGains(ControllerGains):
    k: float = 1.0


class NoUnit(FilterlessController):
    name = "no_unit"
    error_names = ()
    gains_type = UnitlessGains

    def evaluate(self, x, xb, estimator, ops):
        return LawEvaluation(0.0 * x[0], (), estimator, None)


# a working plugin in the same distribution: the policy adaptor, u = 0 (the passive law's command)
ZeroPolicy = policy_law("zero_policy", lambda observation: 0.0)
'''

BROKEN_ENTRY_POINTS = {
    "import_error": "no_such_module_anywhere:Law",
    "wrong_signature": "broken_laws:WrongSignature",
    "not_finite": "broken_laws:NotFinite",
    "no_unit": "broken_laws:NoUnit",
    "ii": "broken_laws:NotFinite",  # a built-in's name
    "zero_policy": "broken_laws:ZeroPolicy",
}


def write_broken_distribution(target: Path) -> Path:
    """A distribution `broken-laws` with the entry points above, as pip would leave it."""
    (target / "broken_laws.py").write_text(textwrap.dedent(BROKEN_MODULE))
    info = target / "broken_laws-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-laws\nVersion: 0.1\n")
    lines = "".join(f"{name} = {value}\n" for name, value in BROKEN_ENTRY_POINTS.items())
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{lines}")
    return target


@pytest.fixture
def on_path() -> Iterator[list[Path]]:
    """Directories to add to sys.path; the registry is reloaded with them and without them after."""
    added: list[Path] = []
    yield added
    for path in added:
        sys.path.remove(str(path))
        for name in [m for m in sys.modules if m.startswith(("my_suspension_law", "broken_laws"))]:
            del sys.modules[name]
    CONTROLLERS.reload()


def add_to_path(on_path: list[Path], path: Path) -> None:
    import importlib

    sys.path.insert(0, str(path))
    on_path.append(path)
    importlib.invalidate_caches()
    CONTROLLERS.reload()


@pytest.fixture(scope="module")
def template_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return install_template(tmp_path_factory.mktemp("template_site"))


def test_the_template_is_found_through_its_entry_point_and_runs_offline(
    template_dir: Path, on_path: list[Path]
) -> None:
    from road_profile.profiles import CosineBump
    from suspension_sim.simulator import simulate

    assert "my_law" not in CONTROLLERS  # not installed in the venv: only on the path below
    add_to_path(on_path, template_dir)
    assert "my_law" in CONTROLLERS
    source = CONTROLLERS.sources()["my_law"]
    assert source.origin == "plugin" and source.distribution.startswith("my-suspension-law")
    assert not source.compiled_step
    law = make_controller("my_law", gain_set="rig_1khz", k_v=3e-3)
    assert law.gains.k_v == 3e-3
    law.law_kernel = "auto"
    assert law.kernel_note() in ("python", "python (my_law has no compiled step)")
    result = simulate(law, CosineBump(), rate_hz=1000.0, duration=1.5, delay_steps=1, on_divergence="stop")
    assert not result.diverged
    passive = simulate(make_controller("passive"), CosineBump(), rate_hz=1000.0, duration=1.5, delay_steps=1)
    # the law did something: its commands move the spool, the passive run's do not
    assert np.max(np.abs(result.u)) > 1e-4 and np.max(np.abs(passive.u)) == 0.0
    assert not np.array_equal(result.states, passive.states)


def test_the_template_law_gains_are_controller_node_parameters(
    template_dir: Path, on_path: list[Path]
) -> None:
    from suspension_controllers.controller_node_parameters import controller_node_specs

    add_to_path(on_path, template_dir)
    specs = {spec.name: spec for spec in controller_node_specs("paper")}
    assert "my_law" in specs["controller"].choices
    assert specs["my_law.k_v"].unit == "V s/m" and specs["my_law.k_v"].default == 2.0e-3


def test_broken_plugins_are_one_line_each_and_the_rest_still_loads(
    tmp_path: Path, on_path: list[Path], caplog: pytest.LogCaptureFixture
) -> None:
    add_to_path(on_path, write_broken_distribution(tmp_path))
    with caplog.at_level("WARNING", logger="suspension_controllers.laws"):
        names = list(CONTROLLERS)
    problems = {p.name: p for p in CONTROLLERS.problems()}
    assert set(problems) == set(BROKEN_ENTRY_POINTS) - {"zero_policy"}
    reasons = {name: problems[name].line() for name in problems}
    assert "import failed: ModuleNotFoundError" in reasons["import_error"]
    assert "evaluate must take (self, x, xb, estimator, ops)" in reasons["wrong_signature"]
    assert "non-finite output on the contract check" in reasons["not_finite"]
    assert "gain 'k' of UnitlessGains has no unit" in reasons["no_unit"]
    assert "taken by a built-in law" in reasons["ii"]
    for name, line in reasons.items():
        assert "\n" not in line and f"'{name}'" in line and "broken-laws 0.1" in line
    # logged once each, one line each
    logged = [r.getMessage() for r in caplog.records if r.name == "suspension_controllers.laws"]
    assert sorted(logged) == sorted(reasons.values())
    # every built-in still loads and runs; the working plugin of the same package too
    assert names[: len(BUILTIN_LAWS)] == list(BUILTIN_LAWS)
    assert CONTROLLERS["ii"] is BUILTIN_LAWS["ii"]
    assert "zero_policy" in names and not set(names) & (set(problems) - {"ii"})
    assert np.isfinite(make_controller("ii").step(0.0, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0], 1e-3))
    with pytest.raises(ValueError, match=r"unknown controller 'not_finite' \(law plugin 'not_finite'"):
        make_controller("not_finite")


def test_a_policy_plugin_runs_like_the_law_it_copies(tmp_path: Path, on_path: list[Path]) -> None:
    from road_profile.profiles import CosineBump
    from suspension_sim.batch import simulate_batch
    from suspension_sim.simulator import simulate

    add_to_path(on_path, write_broken_distribution(tmp_path))
    zero = simulate(make_controller("zero_policy"), CosineBump(), rate_hz=1000.0, duration=1.0)
    passive = simulate(make_controller("passive"), CosineBump(), rate_hz=1000.0, duration=1.0)
    assert np.array_equal(zero.states, passive.states) and np.max(np.abs(zero.states[:, 0])) > 1e-3
    from quarter_car_plant.parameters import PlantParameters

    plants = [PlantParameters().with_alpha_scale(s) for s in (0.9, 1.1)]
    batch = simulate_batch(make_controller("zero_policy"), CosineBump(), plants, rate_hz=1000.0, duration=1.0)
    assert not np.any(batch.diverged) and np.all(batch.u == 0.0)


def _rig(args: list[str], extra_path: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(extra_path), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "suspension_rig.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=900)


def test_rig_laws_and_simulate_with_a_broken_plugin_installed(tmp_path: Path) -> None:
    (tmp_path / "site").mkdir()
    write_broken_distribution(tmp_path / "site")
    listing = _rig(["laws"], tmp_path / "site", tmp_path)
    assert listing.returncode == 1  # a plugin was left out: the listing says so in its exit code
    lines = [line for line in listing.stdout.splitlines() if line.startswith("law plugin")]
    assert len(lines) == len(BROKEN_ENTRY_POINTS) - 1
    assert "| skyhook | plugin | suspension_baselines" in listing.stdout  # the baselines still load
    assert "| zero_policy | plugin | broken-laws 0.1" in listing.stdout
    run = _rig(["simulate", "--controller", "ii", "--gain-set", "rig_1khz", "--duration", "0.2"],
               tmp_path / "site", tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stderr.count("law plugin ") == len(BROKEN_ENTRY_POINTS) - 1  # one line per broken plugin
    assert all(line.startswith("law plugin ") for line in run.stderr.splitlines())


def test_rig_score_ranks_the_template_plugin_and_is_deterministic(template_dir: Path, tmp_path: Path) -> None:
    outputs = []
    for i in range(2):
        out = tmp_path / f"score{i}"
        # the 20 kHz part runs the same code at another timing: left out here for time
        result = _rig(["score", "my_law", "passive", "--no-builtins", "--case", "1", "--draws", "2",
                       "--part", "paper_1khz_delay", "--part", "robustness", "--workers", "1",
                       "--out", str(out)], template_dir, tmp_path)
        assert result.returncode == 0, result.stderr[-3000:]
        assert "my_law" in result.stdout and "[" in result.stderr  # the progress lines
        outputs.append({name: (out / name).read_text() for name in ("ranking.csv", "cases.csv")})
    assert outputs[0] == outputs[1]
    cases = outputs[0]["cases.csv"].splitlines()
    header = cases[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in cases[1:]]
    assert {r["part"] for r in rows} == {"paper_1khz_delay", "robustness"}
    assert {r["law"] for r in rows} == {"my_law", "passive"}
    robustness = [r for r in rows if r["part"] == "robustness"]
    assert all(r["runs"] == "2" for r in robustness)
    # the two laws did differ (a table of equal rows would pass the determinism check trivially)
    assert len({r["rms_body_acceleration"] for r in robustness}) == 2
    info = (tmp_path / "score0" / "score.json").read_text()
    assert '"benchmark_version": 1' in info and '"standard": false' in info
    assert (tmp_path / "score0" / "score.png").stat().st_size > 1000
