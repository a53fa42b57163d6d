"""suspension_rig.law_warm_up: the run's compiled law is compiled before its nodes start, once per
set-up, and a set-up that cannot be built is a RigError before any node runs."""

from __future__ import annotations

from typing import Any

import pytest

from suspension_rig import law_warm_up, run_plan
from suspension_rig.errors import RigError
from suspension_rig.scenario import CONTROLLER_NODE, resolve


def controller_values(**changes: Any) -> dict[str, Any]:
    return {**resolve("realtime_1khz_demo").effective(CONTROLLER_NODE), **changes}


def setup_of(**changes: Any) -> dict[str, Any] | None:
    """What the plan hands the launcher for a demo controller changed by ``changes``."""
    return law_warm_up.kernel_setup(controller_values(**changes))


def test_only_a_controller_that_runs_compiled_kernels_is_compiled_first() -> None:
    assert law_warm_up.kernel_setup(controller_values(law_kernel="python", compensation="none")) is None
    setup = law_warm_up.kernel_setup(controller_values())  # the demo: compiled I&I with profile
    assert setup is not None and set(setup) == set(law_warm_up.KERNEL_KEYS)
    assert setup["controller"] == "ii" and setup["compensation"] == "profile"
    # the Python law with delay compensation still runs the compensator's compiled prediction
    assert law_warm_up.kernel_setup(controller_values(law_kernel="python")) is not None


def test_the_plan_says_what_is_compiled_first() -> None:
    demo = run_plan.plan_run("realtime_1khz_demo", domain_id=5)
    assert demo.law_kernels is not None and demo.law_kernels["law_kernel"] == "compiled"
    assert "compiled first (law_warm_up): controller='ii'" in demo.describe()
    # the lockstep paper cases run the Python law without compensation: nothing to compile
    assert run_plan.plan_run("paper_case1_nominal", domain_id=5).law_kernels is None
    # an external controller is not the rig's to compile
    assert run_plan.plan_run("realtime_1khz_demo", domain_id=5, external_controller=True).law_kernels is None


def test_a_law_that_cannot_be_built_fails_the_warm_up_with_the_reason() -> None:
    said: list[str] = []
    warm = law_warm_up.start(setup_of(controller="no_such_law"), said.append)
    assert warm is not None and "compiling no_such_law's kernels" in said[0]
    with pytest.raises(RigError, match=r"compiling no_such_law's kernels failed \(exit 1\): .*no_such_law"):
        warm.wait()
    # a failed set-up is not remembered as compiled: the next run tries again
    again = law_warm_up.start(setup_of(controller="no_such_law"), said.append)
    assert again is not None
    again.cancel()
    assert again.process.poll() is not None


def test_a_set_up_is_compiled_once_per_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(law_warm_up, "_warmed", set())
    values = setup_of(compensation="none")  # the compiled law alone: the quickest compile
    assert values is not None
    said: list[str] = []
    warm = law_warm_up.start(values, said.append)
    assert warm is not None
    warm.wait()
    assert said[-1].startswith("compiled in ")
    assert law_warm_up.start(values, said.append) is None  # compiled already: nothing to start
    other = law_warm_up.start({**values, "controller": "backstepping"}, said.append)
    assert other is not None  # another law is another set-up
    other.cancel()
