"""Control laws from other packages: the entry-point group ``suspension_controllers.laws``.

A package adds a law with no edit in this project by declaring, in its setup.py (or
pyproject.toml),

    entry_points={"suspension_controllers.laws": ["my_law = my_package.my_law:MyLaw"]}

where ``MyLaw`` is a ``Controller`` subclass whose ``name`` is the entry point's name
(docs/writing_a_controller.md). ``registry.CONTROLLERS`` loads every such entry point the first
time it is read and checks each against the contract (``contract_problem``). A plugin that
cannot be imported or breaks the contract is left out with one line naming it and the reason
(``PluginProblem.line``, logged once on the ``suspension_controllers.laws`` logger, which
prints to stderr when logging is not configured); the other laws still load.

Plugins run on the Python path: the compiled step (``law_kernel``) exists for the built-in
model-based laws only, and ``LawSource.compiled_step`` says so for every law (``rig laws``).
"""

from __future__ import annotations

import inspect
import logging
import math
import re
from dataclasses import dataclass, is_dataclass
from importlib import metadata
from typing import Any, Callable, Mapping

import numpy as np

from parameter_schema.spec import field_spec
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.base import Controller, ControllerDivergedError
from suspension_controllers.gains import GAIN_SETS, ControllerGains
from suspension_controllers.law_kernel import LAW_IDS

ENTRY_POINT_GROUP = "suspension_controllers.laws"
LOGGER = logging.getLogger("suspension_controllers.laws")
# a law's name is a ROS parameter namespace (`<law>.<gain>`) and a CLI choice
LAW_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
# states of the contract check [SI: m, m/s, m, m/s, Pa, m]: rest, and a car moving on a bump
CONTRACT_STATES = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.02, 0.3, 0.01, -0.4, 2.0e5, 1.0e-4),
)
CONTRACT_STEPS = 5
CONTRACT_DT = 1.0e-3  # [s]
# the methods the loop calls, with the parameters it passes (by position, except reset's keywords)
_METHODS = ("evaluate", "internal_rates", "advance", "estimator_from_estimate", "reset", "step")


@dataclass(frozen=True)
class LawSource:
    """Where a law comes from, and how it runs."""

    name: str
    origin: str  # "built-in" or "plugin"
    distribution: str  # the package that provides it ("suspension_controllers" for the built-ins)
    target: str  # "module:Class"
    compiled_step: bool  # a numba step exists (law_kernel compiled/auto); False: always its Python code


@dataclass(frozen=True)
class PluginProblem:
    """A law plugin that was not loaded, and why."""

    name: str  # the entry point's name
    target: str  # the entry point's value, "module:Class"
    distribution: str
    reason: str

    def line(self) -> str:
        return (f"law plugin {self.name!r} ({self.target} from {self.distribution}) not loaded: "
                f"{self.reason}")


def _distribution(entry_point: metadata.EntryPoint) -> str:
    dist = getattr(entry_point, "dist", None)
    if dist is None:
        return "an unknown distribution"
    return f"{dist.metadata['Name']} {dist.version}"


def builtin_source(cls: type[Controller]) -> LawSource:
    return LawSource(cls.name, "built-in", "suspension_controllers", f"{cls.__module__}:{cls.__qualname__}",
                     cls.name in LAW_IDS)


def _signature_problem(cls: type[Controller]) -> str | None:
    for method in _METHODS:
        theirs = getattr(cls, method)
        ours = getattr(Controller, method)
        if theirs is ours:
            continue
        if not callable(theirs):
            return f"{method} is not a method"
        mine = list(inspect.signature(ours).parameters.values())
        got = list(inspect.signature(theirs).parameters.values())
        if any(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in got):
            continue  # *args/**kwargs accept what the loop passes
        if len(got) != len(mine):
            wanted = ", ".join(p.name for p in mine)
            return f"{method} must take ({wanted}), got ({', '.join(p.name for p in got)})"
        if method == "reset" and [p.name for p in got[3:]] != ["xb", "theta_hat"]:
            return "reset must take (self, x, t, xb, theta_hat): xb and theta_hat are passed by name"
    return None


def _gains_problem(cls: type[Controller]) -> str | None:
    gains_type = getattr(cls, "gains_type", None)
    if not (isinstance(gains_type, type) and issubclass(gains_type, ControllerGains)
            and is_dataclass(gains_type)):
        return f"gains_type must be a ControllerGains dataclass, got {gains_type!r}"
    import dataclasses

    for f in dataclasses.fields(gains_type):
        spec = field_spec(f)  # declared by gains.gain(...): unit, doc, bounds
        if spec is None or not spec.unit.strip():
            return f"gain {f.name!r} of {gains_type.__name__} has no unit (declare it with gains.gain(...))"
        if not spec.description.strip():
            return f"gain {f.name!r} of {gains_type.__name__} has no doc"
        if spec.minimum != 0.0 or spec.kind != "float":
            return f"gain {f.name!r} of {gains_type.__name__} has no constraint (positive or non_negative)"
        if spec.maximum is None or not math.isfinite(spec.maximum) or not spec.maximum_reason:
            return f"gain {f.name!r} of {gains_type.__name__} has no upper bound (maximum, bound_reason)"
    for gain_set in GAIN_SETS:
        try:
            gains_type.from_set(gain_set)
        except (ValueError, TypeError) as exc:
            return f"gain set {gain_set!r}: {exc}"
    return None


def _finite(value: object) -> bool:
    try:
        return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
    except (TypeError, ValueError):
        return False


def _run_problem(cls: type[Controller]) -> str | None:
    """Run the law a few steps on one plant and on a batch of two: finite commands and state."""
    nominal = PlantParameters()
    for x0 in CONTRACT_STATES:
        law = cls(nominal, cls.gains_type())
        law.reset(x0, 0.0)
        for k in range(CONTRACT_STEPS):
            try:
                u = law.step(k * CONTRACT_DT, x0, CONTRACT_DT)
            except ControllerDivergedError as exc:
                return f"non-finite output on the contract check at state {x0}: {exc}"
            if not isinstance(u, (float, int)) or not math.isfinite(u):
                return f"step returned {u!r} at state {x0} (a finite float is required)"
        state = law.internal_state()
        bad = [key for key, value in state.items() if not _finite(value)]
        if bad:
            return f"internal_state has non-finite {', '.join(bad)} at state {x0}"
    batch = np.array(CONTRACT_STATES)
    law = cls(nominal, cls.gains_type())
    law.reset(batch, 0.0)
    try:
        u = law.step(0.0, batch, CONTRACT_DT)
    except ControllerDivergedError as exc:
        return f"non-finite output on the contract check on a batch: {exc}"
    if np.shape(u) != (len(batch),) or not _finite(u):
        return f"on a batch of {len(batch)} plants step returned {u!r} (finite, shape ({len(batch)},) needed)"
    return None


def contract_problem(cls: Any, name: str) -> str | None:
    """Why ``cls`` (loaded under entry point ``name``) cannot be a law, or None if it can."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        return f"{cls!r} is not a suspension_controllers.base.Controller subclass"
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(getattr(cls, "__abstractmethods__", ())))
        return f"{cls.__name__} does not implement {missing}"
    law_name = getattr(cls, "name", None)
    if law_name != name:
        return f"the class's name is {law_name!r}, not the entry point's name {name!r}"
    if not LAW_NAME.match(name):
        return f"name {name!r} must be lower case letters, digits and _ (it is a ROS parameter namespace)"
    errors = getattr(cls, "error_names", None)
    if not (isinstance(errors, tuple) and all(isinstance(e, str) and e.isidentifier() for e in errors)):
        return f"error_names must be a tuple of identifiers, got {errors!r}"
    if not isinstance(getattr(cls, "adaptive", None), bool):
        return f"adaptive must be a bool, got {getattr(cls, 'adaptive', None)!r}"
    for check in (_gains_problem, _signature_problem, _run_problem):
        try:
            problem = check(cls)
        except Exception as exc:  # the plugin's own code failed on the contract check
            problem = f"contract check failed: {type(exc).__name__}: {exc}"
        if problem:
            return problem
    return None


def load_plugins(
    taken: Mapping[str, type[Controller]],
    entry_points: Callable[[], Any] | None = None,
) -> tuple[dict[str, type[Controller]], dict[str, LawSource], list[PluginProblem]]:
    """Every law of the entry-point group that passes the contract, by name, with its source, and
    the plugins left out. ``taken``: the names already in use (the built-ins)."""
    found = (entry_points or (lambda: metadata.entry_points(group=ENTRY_POINT_GROUP)))()
    laws: dict[str, type[Controller]] = {}
    sources: dict[str, LawSource] = {}
    problems: list[PluginProblem] = []
    for ep in sorted(found, key=lambda e: e.name):
        dist = _distribution(ep)

        def fail(reason: str, ep: Any = ep, dist: str = dist) -> None:
            problems.append(PluginProblem(ep.name, ep.value, dist, reason))

        if ep.name in taken or ep.name in laws:
            owner = "a built-in law" if ep.name in taken else sources[ep.name].distribution
            fail(f"the name {ep.name!r} is taken by {owner}")
            continue
        try:
            cls = ep.load()
        except Exception as exc:  # an import error of the plugin's own code: reported, not fatal
            fail(f"import failed: {type(exc).__name__}: {exc}")
            continue
        problem = contract_problem(cls, ep.name)
        if problem:
            fail(problem)
            continue
        laws[ep.name] = cls
        sources[ep.name] = LawSource(ep.name, "plugin", dist, ep.value, False)
    for left_out in problems:
        LOGGER.warning(left_out.line())
    return laws, sources, problems
