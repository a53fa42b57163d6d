"""Controllers by name, and the gain parameters the ROS node declares (``<name>.<gain>``).

``CONTROLLERS`` is the one list of laws: the built-ins (``BUILTIN_LAWS``) and the plugins of the
entry-point group ``suspension_controllers.laws`` (``law_plugins``), loaded on first use. Every
place that lists laws (the controller node's ``controller`` choices and ``<law>.<gain>``
parameters, the CLI, campaigns, studies, ``rig score``, the generated parameter docs) reads it.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterator, Mapping

from parameter_schema.spec import ParamSpec
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.adaptive_backstepping import AdaptiveBackstepping
from suspension_controllers.adaptive_immersion_invariance import AdaptiveImmersionInvariance
from suspension_controllers.backstepping import Backstepping
from suspension_controllers.base import Controller
from suspension_controllers.gains import GAIN_SETS, ControllerGains, constraint_of
from suspension_controllers.immersion_invariance import ImmersionInvariance
from suspension_controllers.law_plugins import LawSource, PluginProblem, builtin_source, load_plugins
from suspension_controllers.passive import Passive
from suspension_controllers.zero_force import ZeroForce

BUILTIN_LAWS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        Passive,
        ZeroForce,
        Backstepping,
        ImmersionInvariance,
        AdaptiveImmersionInvariance,
        AdaptiveBackstepping,
    )
}


class LawRegistry(Mapping[str, type[Controller]]):
    """Law name -> class: the built-ins, then the plugins in name order (loaded on first read)."""

    def __init__(self, builtins: Mapping[str, type[Controller]]) -> None:
        self._builtins = dict(builtins)
        self._laws: dict[str, type[Controller]] | None = None
        self._sources: dict[str, LawSource] = {}
        self._problems: list[PluginProblem] = []

    def _loaded(self) -> dict[str, type[Controller]]:
        if self._laws is None:
            plugins, sources, problems = load_plugins(self._builtins)
            self._sources = {name: builtin_source(cls) for name, cls in self._builtins.items()}
            self._sources.update(sources)
            self._problems = problems
            self._laws = {**self._builtins, **plugins}
        return self._laws

    def __getitem__(self, name: str) -> type[Controller]:
        return self._loaded()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._loaded())

    def __len__(self) -> int:
        return len(self._loaded())

    def sources(self) -> dict[str, LawSource]:
        """Where each law comes from and whether it has a compiled step."""
        self._loaded()
        return dict(self._sources)

    def problems(self) -> tuple[PluginProblem, ...]:
        """The plugins that were not loaded, each with its reason."""
        self._loaded()
        return tuple(self._problems)

    def reload(self) -> None:
        """Look the entry points up again (after a package was installed into this process's path)."""
        self._laws = None


CONTROLLERS = LawRegistry(BUILTIN_LAWS)


def adaptive_laws() -> tuple[str, ...]:
    """The laws that estimate theta (``Controller.adaptive``)."""
    return tuple(name for name, cls in CONTROLLERS.items() if cls.adaptive)


def has_compiled_step(name: str) -> bool:
    """Whether law ``name`` has a numba step (law_kernel compiled/auto); else it runs its Python code."""
    controller_class(name)
    return CONTROLLERS.sources()[name].compiled_step


def controller_class(name: str) -> type[Controller]:
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        valid = ", ".join(CONTROLLERS)
        failed = [problem.line() for problem in CONTROLLERS.problems() if problem.name == name]
        why = f" ({failed[0]})" if failed else ""
        raise ValueError(f"unknown controller {name!r}{why}; valid controllers: {valid}") from None


def make_gains(name: str, gain_set: str = "paper", **gain_overrides: float) -> ControllerGains:
    """The gains of controller ``name`` from a named set, with overrides (validated)."""
    return controller_class(name).gains_type.from_set(gain_set, **gain_overrides)


def make_controller(
    name: str, plant_params: PlantParameters | None = None, gain_set: str = "paper", **gain_overrides: float
) -> Controller:
    """A controller by name; unknown name, gain set or gain, or an invalid value -> ValueError."""
    cls = controller_class(name)
    return cls(plant_params, make_gains(name, gain_set, **gain_overrides))


def gain_parameters(
    gain_set: str = "paper", controllers: tuple[str, ...] | None = None
) -> list[ParamSpec]:
    """Every gain of every controller (or of ``controllers``) as its spec named ``<law>.<gain>``
    (e.g. ``ii.p1``), its default the value in ``gain_set``."""
    out = []
    for name in controllers if controllers is not None else tuple(CONTROLLERS):
        gains = make_gains(name, gain_set)
        out += [dataclasses.replace(f, name=f"{name}.{f.name}", default=getattr(gains, f.name))
                for f in gains.fields()]
    return out


def gain_sets() -> dict[str, str]:
    """Gain set name -> description."""
    return dict(GAIN_SETS)


def describe() -> dict[str, Any]:
    """Controllers, their error coordinates and gain fields, and the gain sets (for docs and --help)."""
    return {
        "gain_sets": gain_sets(),
        "controllers": {
            name: {
                "error_names": cls.error_names,
                "adaptive": cls.adaptive,
                "origin": CONTROLLERS.sources()[name].origin,
                "distribution": CONTROLLERS.sources()[name].distribution,
                "compiled_step": CONTROLLERS.sources()[name].compiled_step,
                "gains": {f.name: (f.unit, f.description, constraint_of(f))
                          for f in cls.gains_type.fields()},
            }
            for name, cls in CONTROLLERS.items()
        },
        "plugin_problems": [problem.line() for problem in CONTROLLERS.problems()],
    }
