"""``simulate``'s sample loop in one numba call, where a single plant and a law can run so.

When the plant runs on the compiled kernel, the law is one of the four with a compiled step
(``suspension_controllers.law_kernel.LAW_IDS``, its own class) and there is no delay
compensation, the whole run is ``numba_law_step.run_loop``: the law step compiled from the laws'
own source, the plant's ``single_hold_interval`` and ``SampledPlant``'s clip and delay line, the
same operations in the same order as the Python loop (the same states, commands and internal
states bit for bit: tests/suspension_sim/test_compiled_run.py), without a Python call per sample.
A run that diverges raises, or stops, with the error and at the sample the Python loop would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import STATE_NAMES
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.sampled_plant import SampledPlant
from suspension_controllers.base import Controller, ControllerDivergedError, LawEvaluation
from suspension_controllers.compiled_law_terms import law_vector
from suspension_controllers.law_kernel import LAW_IDS, compiled_step_module, resolve_law_kernel
from suspension_controllers.registry import BUILTIN_LAWS


@dataclass
class CompiledRun:
    """What ``run_compiled`` recorded: the samples done and the error that ended the run early."""

    states: NDArray[np.float64]  # (done, 6) x_k
    u: NDArray[np.float64]  # (done,) u_k
    u_applied: NDArray[np.float64]  # (done,) the command the plant held over [t_k, t_k+1)
    internal: dict[str, NDArray[np.float64]]  # Controller.internal_state() per sample, by key
    error: FloatingPointError | None  # PlantDivergedError or ControllerDivergedError, or None


def compiled_loop_law(controller: object, plant: QuarterCarPlant,
                      law_kernel: str | None) -> tuple[Controller, int] | None:
    """(the controller, the law id) ``run_compiled`` would run, or None: the Python loop runs.

    ``law_kernel`` is ``SimulationSettings.law_kernel``: "python" keeps the Python loop, None
    (the controller's own) and "compiled"/"auto" take the compiled one where it can run."""
    if plant.kernel != "compiled" or not isinstance(controller, Controller):
        return None
    if law_kernel is not None and resolve_law_kernel(law_kernel) != "compiled":
        return None
    law_id = LAW_IDS.get(controller.name)
    if law_id is None or type(controller) is not BUILTIN_LAWS.get(controller.name):
        return None  # a plugin or a subclass: its own Python code
    return controller, law_id


def run_compiled(controller: Controller, law_id: int, plant: QuarterCarPlant, sampled: SampledPlant[float],
                 t_list: list[float], r_list: list[float], rd_list: list[float], dt: float) -> CompiledRun:
    """The run of ``simulate``'s loop over the samples of ``t_list``, from the plant's and the
    controller's current state (the controller reset); the controller is left as the Python
    loop leaves it."""
    kernels = compiled_step_module()
    n = len(t_list)
    xb, estimator = controller.float_internal_state()
    # the plant's own (scaled) state, parameter vector and delay line, as its Python step reads them
    pending = np.array(sampled._pending, dtype=np.float64)
    states = np.empty((n, 6))
    records = np.empty((n, kernels.REC_SIZE))
    info = np.empty(15)
    roads = np.column_stack((np.asarray(r_list, dtype=float), np.asarray(rd_list, dtype=float)))
    pg = law_vector(controller.params, controller.gains, controller.gains_type)
    status, k = kernels.run_loop(
        law_id, np.array(plant._y), xb, estimator, dt, sampled.dt, plant.substeps,
        roads, plant._parameter_vector(), pg, sampled.command_limit, pending, states, records, info)
    done = k + 1 if status == kernels.PLANT_NOT_FINITE else k
    error: FloatingPointError | None = None
    if status == kernels.LAW_NOT_FINITE:
        u, xb_next, estimator_next = info[0], info[1], info[2]
        error = ControllerDivergedError(
            f"{controller.name}: command or internal state not finite at t={t_list[k]:.6f} s "
            f"(u={float(u)!r}, xb={float(xb_next)!r}, theta estimator={float(estimator_next)!r}; "
            "compiled law step)")
    elif status == kernels.PLANT_NOT_FINITE:
        name, value = next((name, float(v)) for name, v in zip(STATE_NAMES, info[1:7])
                           if not math.isfinite(v))
        error = PlantDivergedError(
            f"plant state {name} became {value} at t={k / sampled.rate_hz + sampled.dt:.6f} s "
            f"(command u={float(info[0]):g} m)")
    errors = {name: records[:done, kernels.REC_ERRORS + i] for i, name in enumerate(controller.error_names)}
    internal = {"u": records[:done, kernels.REC_U], "xb": records[:done, kernels.REC_XB],
                "theta_hat": records[:done, kernels.REC_THETA], **errors,
                "xb_next": records[:done, kernels.REC_XB_NEXT],
                "theta_hat_next": records[:done, kernels.REC_THETA_NEXT]}
    last = done - 1  # the last sample the controller stepped
    if last >= 0:
        x: tuple[float, ...] = tuple(states[last].tolist())
        row = records[last].tolist()
        errors_used = tuple(row[kernels.REC_ERRORS:kernels.REC_ERRORS + len(errors)])
        ev = LawEvaluation(row[kernels.REC_U], errors_used, row[kernels.REC_THETA])
        controller.record_compiled_step(x, row[kernels.REC_XB], float(info[13]), float(info[14]), ev)
        controller.t = t_list[last] + dt
    return CompiledRun(states[:done], records[:done, kernels.REC_U], records[:done, kernels.REC_APPLIED],
                       internal, error)
