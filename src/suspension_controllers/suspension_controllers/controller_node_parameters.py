"""The controller node's ROS parameters (pure table, built from the controllers' gain API).

Besides the node's own settings there is one parameter per gain of every law, namespaced by
the law's name (``ii.p1``, ``backstepping.c1``, ...). Their defaults come from the gain set
named by ``gain_set``, so the table depends on it.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from parameter_schema.spec import ParamSpec
from quarter_car_plant.model_parameter_specs import plant_model_specs
from rig_runtime.common_parameters import (
    pipeline_steps,
    rate_hz,
    run_id,
    startup_observers,
    startup_sample_readers,
    startup_subscribers,
    startup_timeout,
    substeps,
)
from rig_runtime.rig_topics import CONTROLLER_COMMAND, CONTROLLER_COMMAND_SAMPLED, CONTROLLER_STATUS
from suspension_controllers.base import Controller
from suspension_controllers.delay_compensation import COMPENSATIONS
from suspension_controllers.gains import gain_set_names
from suspension_controllers.law_kernel import DEFAULT_LAW_KERNEL, LAW_KERNELS
from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE, ROAD_ESTIMATES


def controller_classes() -> dict[str, type[Controller]]:
    from suspension_controllers.registry import CONTROLLERS

    return dict(CONTROLLERS)


def base_specs() -> tuple[ParamSpec, ...]:
    names = tuple(controller_classes())
    return (
        ParamSpec("controller", "ii", "", "control law; a change takes effect at the next state, bumplessly",
                  choices=names),
        ParamSpec("gain_set", "paper", "", "named gain set the <law>.<gain> parameters start from",
                  choices=gain_set_names(), read_only=True),
        rate_hz("the plant's sample rate; the law advances 1 / rate_hz per state"),
        ParamSpec("theta_hat_scale", 1.0, "1",
                  "initial estimate of adaptive laws: thetahat(0) = theta_hat_scale * nominal alpha A",
                  minimum=0.0, exclusive_minimum=True, read_only=True),
        run_id("the run this node belongs to (the launcher sets it); states of another run are foreign "
               "traffic and stop the node (exit 5); empty: follow the first run heard from"),
        startup_subscribers(1, f"matched subscriptions of {CONTROLLER_COMMAND} to wait for before answering "
                               "the first state (the plant = 1); 0 answers at once"),
        startup_observers(f"recorders or observers that must also have subscribed to {CONTROLLER_COMMAND} "
                          f"and {CONTROLLER_STATUS} before the first state is answered (the launcher: 1 "
                          "when recording)"),
        startup_sample_readers(CONTROLLER_COMMAND_SAMPLED, "the first state is answered"),
        startup_timeout("those subscribers"),
        pipeline_steps("d: the plant's pipelined timing applies each command d periods after its state (the "
                       "launcher sets the plant's d); commands say it, a plant with another d rejects them; "
                       "the state queue holds d + 1 states so none is lost while one is computed. 0: same "
                       "period"),
        ParamSpec("compensation", "none", "",
                  "delay compensation (suspension_controllers.delay_compensation): none = the law on the "
                  "measured state; predictor = the law on the state predicted pipeline_steps periods ahead "
                  "(nominal model, commands in flight, the road as road_estimate says); profile = as "
                  "predictor, and "
                  "the command carries substeps sub-commands, the law run along the prediction at "
                  "substeps x rate_hz",
                  choices=COMPENSATIONS, read_only=True),
        ParamSpec("road_estimate", DEFAULT_ROAD_ESTIMATE, "",
                  "what the predictor assumes of the road it does not measure: wheel = estimated from the "
                  "wheel velocity's one-period prediction error and extrapolated over the horizon "
                  "(suspension_controllers.road_estimate); none = r = r' = 0",
                  choices=ROAD_ESTIMATES, read_only=True),
        substeps("the plant's RK4 substeps per sample (for the predictor and profiles)"),
        ParamSpec("law_kernel", DEFAULT_LAW_KERNEL, "",
                  "how the law runs (suspension_controllers.law_kernel): python = its Python code (the "
                  "reference); compiled = numba, the law's step and with predictor/profile the whole period "
                  "in one call, the same commands bit for bit (needs numba: the node does not start "
                  "without); auto = compiled where numba is installed. Laws without a compiled step "
                  "(passive, zero_force, plugins: `rig laws`) always run their Python code",
                  choices=LAW_KERNELS, read_only=True),
        ParamSpec("test_nan_command_step", -1, "sample",
                  "testing only: publish NaN instead of the command answering this step (-1: never)",
                  minimum=-1),
    ) + plant_model_specs("nominal", "plant the controller believes")


def gain_specs(gain_set: str) -> tuple[ParamSpec, ...]:
    """``<law>.<gain>`` for every law, defaults from ``gain_set``."""
    specs: list[ParamSpec] = []
    for law, cls in controller_classes().items():
        gains_type = cls.gains_type
        start = gains_type.from_set(gain_set).as_dict()
        # each gain's own spec (gains.gain), renamed into the node's namespace with the set's value.
        # The upper bound is checked by the gains (controller_node's on-set check), whose refusal
        # gives its reason; a ROS range would answer first, without it: the bound moves into the text
        specs += [dataclasses.replace(f, name=f"{law}.{f.name}", default=float(start[f.name]),
                                      description=f"{law}: {f.description}; at most {f.maximum:g}: "
                                                  f"{f.maximum_reason}",
                                      maximum=None, maximum_reason="")
                  for f in gains_type.fields()]
    return tuple(specs)


def controller_node_specs(gain_set: str = "paper") -> tuple[ParamSpec, ...]:
    if gain_set not in gain_set_names():
        raise ValueError(f"unknown gain set {gain_set!r}; valid gain sets: {', '.join(gain_set_names())}")
    return base_specs() + gain_specs(gain_set)


def law_gains(values: Mapping[str, Any], law: str) -> dict[str, float]:
    """The ``law.*`` entries of a parameter mapping, as gain keyword arguments."""
    prefix = law + "."
    return {k[len(prefix):]: float(v) for k, v in values.items() if k.startswith(prefix)}
