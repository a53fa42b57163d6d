"""Campaign files: the YAML schema, its validation and the reproducible draws (no Dask, no ROS).

A campaign is a grid and/or random draws over the road, the true plant, the controller and the
loop's timing (docs/campaigns.md). Every leaf value of ``timing``, ``road``, ``plant`` and
``controller`` is one of

- a plain value (fixed for every run),
- ``{grid: [v, ...]}``: an axis of the grid (every cell of the cartesian product is run),
- a draw per run: ``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}``, ``{normal: [mean, sd]}``,
  ``{integers: [lo, hi]}`` (hi inclusive), ``{choice: [v, ...]}``, or the word ``draw`` for a
  seed (an integer drawn per run).

The runs are cells x ``draws``; draw j has the same random values in every cell (common random
numbers: every law meets the same roads and plants). Each drawn value comes from its own stream
``default_rng([seed, crc32(path)])``, so adding a parameter to a file leaves the others' draws
as they were. ``load_campaign`` validates everything (every drawn road, plant and gain set is
built once) and raises ``CampaignError``, one line naming the file and the key, before any run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Hashable, Iterable, Mapping, cast

import numpy as np

from quarter_car_plant.parameters import PlantParameters
from suspension_sim.metrics import METRIC_UNITS

FORMAT_VERSION = 1
DRAW_KINDS = ("uniform", "loguniform", "normal", "integers", "choice")
SPEC_KINDS = ("grid", *DRAW_KINDS)
SEED_WORD = "draw"
SEED_RANGE = 2**31 - 1
TOP_KEYS = (
    "name",
    "description",
    "seed",
    "draws",
    "timing",
    "road",
    "plant",
    "controller",
    "metrics",
    "chunk_draws",
    "memory_per_chunk_mb",
)
PlainValue = str | int | float | bool | None
"""A leaf value of a campaign file as YAML gives it (a number, a name, a flag, null)."""

TIMING_DEFAULTS: dict[str, PlainValue] = {
    "duration": 3.0,
    "rate_hz": 1000.0,
    "substeps": 10,
    "delay_steps": 0,
    "compensation": "none",
    "command_limit": 1.0,
}
CONTROLLER_KEYS = ("law", "gain_set", "theta_hat_scale", "gains")
PLANT_EXTRA_KEYS = ("alpha_scale", "payload")  # beside every PlantParameters field
# the summary needs these whatever the file keeps
REQUIRED_METRICS = (
    "rms_body_acceleration",
    "peak_body_acceleration",
    "peak_suspension_travel",
    "travel_exceeded",
    "diverged",
)
MAX_RUNS = 1_000_000
MAX_DRAWS_PER_CHUNK = 200  # members of one batch call: ~60 MB at 3 s, 1 kHz; enough to amortise the loop
DEFAULT_MEMORY_PER_CHUNK_MB = 512.0


class CampaignError(ValueError):
    """A campaign file that cannot run: one line naming the file and the key."""


@dataclass(frozen=True)
class Spec:
    """One leaf of the file: fixed, a grid axis or a per-run draw."""

    path: str  # e.g. "plant.m_b"
    kind: str  # "fixed", "grid", one of DRAW_KINDS, or "seed"
    values: tuple[PlainValue, ...]

    @property
    def is_grid(self) -> bool:
        """An axis of the grid."""
        return self.kind == "grid"

    @property
    def is_draw(self) -> bool:
        """Drawn per run (a distribution or a seed)."""
        return self.kind in DRAW_KINDS or self.kind == "seed"


@dataclass(frozen=True)
class Member:
    """One run of a campaign: every input, plain Python values (it travels to the workers)."""

    run_id: int
    cell: int
    draw: int
    law: str
    gain_set: str
    gains: tuple[tuple[str, float], ...]
    theta_hat_scale: float
    road: str
    road_params: tuple[tuple[str, PlainValue], ...]
    plant: tuple[tuple[str, float], ...]  # alpha_scale, payload and PlantParameters overrides
    timing: tuple[tuple[str, PlainValue], ...]

    @property
    def timing_dict(self) -> dict[str, PlainValue]:
        """The timing by name (duration, rate_hz, ...)."""
        return dict(self.timing)

    def batch_key(self) -> tuple[Hashable, ...]:
        """Members with equal keys run in one batch call (one controller, one timeline)."""
        return (self.law, self.gain_set, self.gains, self.timing)

    def plant_parameters(self, nominal: PlantParameters | None = None) -> PlantParameters:
        """The true plant of this run: ``nominal`` (default ones) with the run's changes."""
        values = dict(self.plant)
        base = nominal or PlantParameters()
        scale = float(values.pop("alpha_scale", 1.0))
        payload = float(values.pop("payload", 0.0))
        if payload:
            values["m_b"] = float(values.get("m_b", base.m_b)) + payload
        return base.replace(**values).with_alpha_scale(scale)


@dataclass
class Campaign:
    """A validated campaign file: its settings, its leaves and every run (``members``)."""

    path: Path
    name: str
    description: str
    seed: int
    draws: int
    specs: list[Spec]
    metrics: tuple[str, ...]
    chunk_draws: int | None
    memory_per_chunk_mb: float
    raw: dict[str, object] = field(repr=False)
    members: list[Member] = field(default_factory=list, repr=False)

    @property
    def grid_axes(self) -> list[Spec]:
        """The leaves that are grid axes, in file order."""
        return [s for s in self.specs if s.is_grid]

    @property
    def drawn(self) -> list[Spec]:
        """The leaves drawn per run, in file order."""
        return [s for s in self.specs if s.is_draw]

    @property
    def cells(self) -> int:
        """Cells of the grid (1 without axes)."""
        return math.prod(len(s.values) for s in self.grid_axes)

    @property
    def runs(self) -> int:
        """Runs: cells x draws."""
        return self.cells * self.draws

    def digest(self) -> str:
        """Identity of the campaign's runs (the file's meaning, not its formatting)."""
        text = json.dumps({"version": FORMAT_VERSION, "campaign": self.raw}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def road_profiles(self) -> tuple[str, ...]:
        """The road profiles the campaign uses, each once, in file order."""
        spec = self._spec("road.profile")
        return tuple(dict.fromkeys(str(v) for v in spec.values))

    def laws(self) -> tuple[str, ...]:
        """The control laws the campaign runs, each once, in file order."""
        return tuple(dict.fromkeys(str(v) for v in self._spec("controller.law").values))

    def _spec(self, path: str) -> Spec:
        for s in self.specs:
            if s.path == path:
                return s
        raise KeyError(path)

    def column_names(self) -> dict[str, str]:
        """Every row column -> its type ("int", "float", "str", "bool"): one schema for every chunk."""
        cols: dict[str, str] = {
            "run_id": "int",
            "cell": "int",
            "draw": "int",
            "chunk": "int",
            "law": "str",
            "gain_set": "str",
            "gains": "str",
            "theta_hat_scale": "float",
            "road": "str",
        }
        from road_profile.registry import PROFILES

        for profile in self.road_profiles():
            for p in PROFILES[profile].parameters:
                kind = (
                    "str" if isinstance(p.default, str) else "int" if isinstance(p.default, int) else "float"
                )
                cols[f"road.{profile}.{p.name}"] = kind
        for s in self.specs:
            if s.path.startswith("plant."):
                cols[s.path] = "float"
        for name in TIMING_DEFAULTS:
            cols[name] = (
                "str" if name == "compensation" else "int" if name in ("substeps", "delay_steps") else "float"
            )
        cols["path"] = "str"
        cols["diverged_at"] = "float"
        for m in self.metrics:
            cols[m] = "bool" if METRIC_UNITS[m] == "bool" else "float"
        return cols


def _fail(where: str, message: str) -> CampaignError:
    return CampaignError(f"{where}: {message}")


def _check_number(where: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(where, f"must be a finite number, got {value!r}")
    return float(value)


def _parse_spec(where: str, path: str, value: object) -> Spec:
    if isinstance(value, list):
        raise _fail(where, f"a list is ambiguous here: write {{grid: {value}}} or {{choice: {value}}}")
    if value == SEED_WORD:
        return Spec(path, "seed", ())
    if not isinstance(value, dict):
        return Spec(path, "fixed", (_plain(where, value),))
    if len(value) != 1 or next(iter(value)) not in SPEC_KINDS:
        raise _fail(
            where,
            f"must be a value or one of {{{', '.join(k + ': [...]' for k in SPEC_KINDS)}}}, got {value!r}",
        )
    kind, args = next(iter(value.items()))
    if not isinstance(args, list) or not args:
        raise _fail(where, f"{kind} needs a non-empty list, got {args!r}")
    if kind in ("grid", "choice"):
        if any(isinstance(v, (dict, list)) for v in args):
            raise _fail(where, f"{kind} values must be plain values, got {args!r}")
        return Spec(path, kind, tuple(_plain(where, v) for v in args))
    if len(args) != 2:
        raise _fail(
            where, f"{kind} needs two numbers [{'lo, hi' if kind != 'normal' else 'mean, sd'}], got {args!r}"
        )
    a, b = (_check_number(where, v) for v in args)
    if kind == "normal" and not b >= 0.0:
        raise _fail(where, f"normal needs sd >= 0, got {b!r}")
    if kind in ("uniform", "loguniform", "integers") and not a <= b:
        raise _fail(where, f"{kind} needs lo <= hi, got {args!r}")
    if kind == "loguniform" and not a > 0.0:
        raise _fail(where, f"loguniform needs lo > 0, got {args!r}")
    if kind == "integers" and not (a.is_integer() and b.is_integer()):
        raise _fail(where, f"integers needs integer bounds, got {args!r}")
    return Spec(path, kind, (a, b))


def _plain(where: str, value: object) -> PlainValue:
    """``value`` if it is a plain YAML value; anything else (a date, a set, ...) is an error."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise _fail(where, f"must be a plain value (a number, a name, true/false), got {value!r}")


def plain_float(value: PlainValue) -> float:
    """``float(value)``, typed: a YAML null is float(None)'s TypeError."""
    if value is None:
        raise TypeError("float() argument must be a string or a real number, not 'NoneType'")
    return float(value)


def _mapping(where: str, value: object, allowed: Iterable[str] | None = None) -> dict[str, object]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _fail(where, f"must be a mapping, got {value!r}")
    if allowed is not None:
        allowed = tuple(allowed)
        unknown = [str(k) for k in value if k not in allowed]
        if unknown:
            raise _fail(where, f"unknown key {unknown[0]!r}; known: {', '.join(allowed)}")
    return {str(k): v for k, v in value.items()}


def _parse_specs(source: str, doc: Mapping[str, object]) -> list[Spec]:
    from road_profile.registry import PROFILES
    from suspension_controllers.gains import GAIN_SETS
    from suspension_controllers.registry import CONTROLLERS

    specs: list[Spec] = []

    def add(path: str, value: object) -> Spec:
        spec = _parse_spec(f"{source}: {path}", path, value)
        specs.append(spec)
        return spec

    timing = _mapping(f"{source}: timing", doc.get("timing"), TIMING_DEFAULTS)
    for name, default in TIMING_DEFAULTS.items():
        spec = add(f"timing.{name}", timing.get(name, default))
        if spec.kind == "seed":
            raise _fail(f"{source}: timing.{name}", "'draw' is for seeds only")

    road = _mapping(f"{source}: road", doc.get("road"), ("profile", *PROFILES))
    profile_spec = add("road.profile", road.get("profile", "bump"))
    if profile_spec.kind not in ("fixed", "grid", "choice"):
        raise _fail(f"{source}: road.profile", "must be a name, {grid: [...]} or {choice: [...]}")
    for profile_name in profile_spec.values:
        if profile_name not in PROFILES:
            raise _fail(
                f"{source}: road.profile",
                f"unknown road profile {profile_name!r}; known: {', '.join(PROFILES)}",
            )
    for name in PROFILES:
        if name in road and name not in profile_spec.values:
            raise _fail(
                f"{source}: road.{name}",
                f"parameters for a profile the campaign never uses "
                f"(road.profile is {list(profile_spec.values)})",
            )
    for name in dict.fromkeys(str(v) for v in profile_spec.values):  # names, checked above
        params = _mapping(
            f"{source}: road.{name}", road.get(name), [p.name for p in PROFILES[name].parameters]
        )
        for key, value in params.items():
            spec = add(f"road.{name}.{key}", value)
            if spec.kind == "seed" and key != "seed":
                raise _fail(f"{source}: road.{name}.{key}", "'draw' is for seeds only")

    plant_fields = [f.name for f in dataclasses.fields(PlantParameters)]
    plant = _mapping(f"{source}: plant", doc.get("plant"), (*PLANT_EXTRA_KEYS, *plant_fields))
    for key, value in plant.items():
        spec = add(f"plant.{key}", value)
        if spec.kind == "seed":
            raise _fail(f"{source}: plant.{key}", "'draw' is for seeds only")

    ctrl = _mapping(f"{source}: controller", doc.get("controller"), CONTROLLER_KEYS)
    if "law" not in ctrl:
        raise _fail(
            f"{source}: controller.law",
            f"missing; one of {', '.join(CONTROLLERS)} (or {{grid: [...]}} of them)",
        )
    law_spec = add("controller.law", ctrl["law"])
    if law_spec.kind not in ("fixed", "grid", "choice"):
        raise _fail(f"{source}: controller.law", "must be a name, {grid: [...]} or {choice: [...]}")
    for law_name in law_spec.values:
        if law_name not in CONTROLLERS:
            raise _fail(f"{source}: controller.law",
                        f"unknown law {law_name!r}; known: {', '.join(CONTROLLERS)}")
    gain_set = add("controller.gain_set", ctrl.get("gain_set", "paper"))
    for set_name in gain_set.values if gain_set.kind in ("fixed", "grid", "choice") else ("?",):
        if set_name not in GAIN_SETS:
            raise _fail(
                f"{source}: controller.gain_set",
                f"unknown gain set {set_name!r}; known: {', '.join(GAIN_SETS)}",
            )
    add("controller.theta_hat_scale", ctrl.get("theta_hat_scale", 1.0))
    gains = _mapping(f"{source}: controller.gains", ctrl.get("gains"), (str(v) for v in law_spec.values))
    for law, values in gains.items():
        names = CONTROLLERS[law].gains_type.field_names()
        for key, value in _mapping(f"{source}: controller.gains.{law}", values, names).items():
            add(f"controller.gains.{law}.{key}", value)
    return specs


def _draw_values(spec: Spec, seed: int, draws: int) -> list[PlainValue]:
    rng = np.random.default_rng([seed, zlib.crc32(spec.path.encode())])
    a = spec.values
    if spec.kind == "seed":
        return [int(v) for v in rng.integers(0, SEED_RANGE, draws)]
    if spec.kind in ("uniform", "loguniform", "normal", "integers"):
        lo, hi = plain_float(a[0]), plain_float(a[1])  # floats already: _parse_spec checked them
        if spec.kind == "uniform":
            return [float(v) for v in rng.uniform(lo, hi, draws)]
        if spec.kind == "loguniform":
            return [float(v) for v in np.exp(rng.uniform(math.log(lo), math.log(hi), draws))]
        if spec.kind == "normal":
            return [float(v) for v in rng.normal(lo, hi, draws)]
        return [int(v) for v in rng.integers(int(lo), int(hi) + 1, draws)]
    picks = rng.integers(0, len(a), draws)
    return [a[int(i)] for i in picks]


def _integer(where: str, value: object, minimum: int, maximum: int | None = None) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or value < minimum
        or (maximum is not None and value > maximum)
    ):
        upper = "" if maximum is None else f" and <= {maximum}"
        raise _fail(where, f"must be an integer >= {minimum}{upper}, got {value!r}")
    return value


def parse_campaign(doc: object, source: str = "campaign") -> Campaign:
    """The campaign of a parsed YAML document, validated (``CampaignError`` on the first problem)."""
    if not isinstance(doc, dict):
        raise CampaignError(f"{source}: a campaign file is a YAML mapping, got {type(doc).__name__}")
    top = _mapping(source, doc, TOP_KEYS)
    seed = _integer(f"{source}: seed", top.get("seed", 0), 0)
    draws = _integer(f"{source}: draws", top.get("draws", 1), 1, MAX_RUNS)
    chunk_draws = top.get("chunk_draws")
    if chunk_draws is not None:
        chunk_draws = _integer(f"{source}: chunk_draws", chunk_draws, 1, 100_000)
    memory = top.get("memory_per_chunk_mb", DEFAULT_MEMORY_PER_CHUNK_MB)
    memory = _check_number(f"{source}: memory_per_chunk_mb", memory)
    if memory < 16.0:
        raise _fail(f"{source}: memory_per_chunk_mb", f"must be >= 16 MB, got {memory!r}")
    metrics = top.get("metrics", list(METRIC_UNITS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(f"{source}: metrics", f"must be a list of metric names, got {metrics!r}")
    for m in metrics:
        if m not in METRIC_UNITS:
            raise _fail(f"{source}: metrics", f"unknown metric {m!r}; known: {', '.join(METRIC_UNITS)}")
    kept = tuple(dict.fromkeys([*metrics, *REQUIRED_METRICS]))
    name = top.get("name", Path(source).stem)
    specs = _parse_specs(source, top)
    campaign = Campaign(
        path=Path(source),
        name=str(name),
        description=str(top.get("description", "")),
        seed=seed,
        draws=draws,
        specs=specs,
        metrics=kept,
        chunk_draws=chunk_draws,
        memory_per_chunk_mb=memory,
        raw=top,
    )
    if campaign.runs > MAX_RUNS:
        raise _fail(
            source,
            f"{campaign.runs} runs ({campaign.cells} cells x {draws} draws), over the limit of {MAX_RUNS}",
        )
    campaign.members = _members(campaign, source)
    return campaign


def load_campaign(path: Path | str) -> Campaign:
    """Read and validate a campaign file; ``CampaignError`` (one line) for any problem."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{path}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "not valid YAML"
        raise CampaignError(f"{path}: not valid YAML{where}: {problem}") from None
    campaign = parse_campaign(doc, str(path))
    campaign.path = path
    return campaign


def _members(campaign: Campaign, source: str) -> list[Member]:
    """Every run, cell-major (run_id = cell * draws + draw), each input checked once per value."""
    from road_profile.registry import make_profile
    from suspension_controllers.registry import CONTROLLERS, make_gains

    draws = campaign.draws
    drawn = {s.path: _draw_values(s, campaign.seed, draws) for s in campaign.drawn}
    fixed = {s.path: s.values[0] for s in campaign.specs if s.kind == "fixed"}
    axes = campaign.grid_axes
    checked: dict[tuple[Hashable, ...], str | None] = {}

    def check(key: tuple[Hashable, ...], where: str, build: Callable[..., object], *args: object,
              **kwargs: object) -> None:
        if key not in checked:
            try:
                build(*args, **kwargs)
                checked[key] = None
            except (ValueError, TypeError) as exc:
                checked[key] = f"{where}: {exc}"
        if checked[key] is not None:
            raise CampaignError(f"{source}: {checked[key]}")

    members: list[Member] = []
    for cell, combo in enumerate(itertools.product(*(s.values for s in axes))):
        grid = {s.path: v for s, v in zip(axes, combo)}
        for j in range(draws):
            values = {**fixed, **grid, **{p: v[j] for p, v in drawn.items()}}
            where = f"cell {cell}, draw {j}"
            timing = tuple((name, values[f"timing.{name}"]) for name in TIMING_DEFAULTS)
            check(("timing", timing), f"timing ({where})", _check_timing, dict(timing))
            profile = str(values["road.profile"])
            prefix = f"road.{profile}."
            road_params = tuple(
                sorted((k[len(prefix) :], v) for k, v in values.items() if k.startswith(prefix))
            )
            check(
                ("road", profile, road_params),
                f"road.{profile} ({where})",
                make_profile,
                profile,
                **dict(road_params),
            )
            plant = tuple(
                sorted(
                    (k[len("plant.") :], _plant_value(k, v))
                    for k, v in values.items()
                    if k.startswith("plant.")
                )
            )
            law = str(values["controller.law"])
            gain_set = str(values["controller.gain_set"])
            gprefix = f"controller.gains.{law}."
            gains = tuple(
                sorted((k[len(gprefix) :], plain_float(v))
                       for k, v in values.items() if k.startswith(gprefix))
            )
            theta = values["controller.theta_hat_scale"]
            member = Member(
                run_id=cell * draws + j,
                cell=cell,
                draw=j,
                law=law,
                gain_set=gain_set,
                gains=gains,
                # a number: checked below (_positive) with the message that names the key
                theta_hat_scale=math.nan if not CONTROLLERS[law].adaptive else cast(float, theta),
                road=profile,
                road_params=road_params,
                plant=plant,
                timing=timing,
            )
            check(("plant", plant), f"plant ({where})", member.plant_parameters)
            check(
                ("gains", law, gain_set, gains),
                f"controller.gains.{law} ({where})",
                make_gains,
                law,
                gain_set,
                **dict(gains),
            )
            if CONTROLLERS[law].adaptive:
                check(("theta", theta), f"controller.theta_hat_scale ({where})", _positive, theta)
            members.append(member)
    return members


def _plant_value(key: str, value: PlainValue) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CampaignError(f"{key}: must be a number, got {value!r}")
    return float(value)


def _positive(value: PlainValue) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value > 0)
    ):
        raise ValueError(f"must be a finite number > 0, got {value!r}")


def _check_timing(timing: Mapping[str, Any]) -> None:  # SimulationSettings(**timing) by field name
    from suspension_sim.simulator import SimulationSettings, check_run_memory

    for name in ("substeps", "delay_steps"):
        value = timing[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    settings = SimulationSettings(**timing)
    if settings.delay_steps >= settings.n_steps:
        raise ValueError(
            f"delay_steps {settings.delay_steps} is not shorter than the run ({settings.n_steps} samples)"
        )
    check_run_memory(settings.duration, settings.rate_hz, 1, what="one run")
