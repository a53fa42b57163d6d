"""The run's compiled law, compiled before its nodes start.

A controller builds its law and warms it (``controller_node.warm_up_law``) before it subscribes,
and the plant waits ``startup_timeout`` (30 s) for it. With numba's on-disk cache warm that takes
about 3 s; with it cold (a fresh clone, an edited law) the compiled I&I law with ``profile``
compensation took 26 s alone and 37 s beside the other nodes' imports on a 2-core VM, so the
first realtime run of a fresh clone failed with "peers not found". The launcher therefore has the
law built and warmed once in a process of its own (``python -m suspension_rig.law_warm_up``,
which fills the cache) while the nodes import and the domain is probed, and releases the nodes
only once it is done: each distinct law set-up once per launcher process, so a section of twelve
runs of four laws compiles four times at most.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from suspension_rig.errors import RigError

Progress = Callable[[str], None]
# the controller parameters that decide which kernels are compiled (gains are values, not types)
KERNEL_KEYS = ("controller", "gain_set", "law_kernel", "compensation", "pipeline_steps", "substeps",
               "road_estimate", "rate_hz")
WARM_UP_TIMEOUT = 600.0  # [s] a cold compile on a loaded 2-core machine takes well under this
_warmed: set[tuple[Any, ...]] = set()  # what this process has had compiled already


def kernel_setup(values: Mapping[str, Any]) -> dict[str, Any] | None:
    """The controller parameters its compiled kernels depend on, or None when it runs none
    (the Python law without delay compensation, or a law outside the registry of compiled ones)."""
    from suspension_controllers.law_kernel import LAW_IDS, resolve_law_kernel

    try:
        kernel = resolve_law_kernel(values["law_kernel"])
    except ValueError:
        return None  # the node itself refuses it, with the reason
    compiled = kernel == "compiled" and values["controller"] in LAW_IDS
    if not compiled and values["compensation"] == "none":
        return None
    return {key: values[key] for key in KERNEL_KEYS}


class WarmUp:
    """The child process compiling one law set-up (``start``); ``wait`` for it to end."""

    def __init__(self, setup: Mapping[str, Any], key: tuple[Any, ...], say: Progress) -> None:
        self.setup, self.key, self.say = setup, key, say
        self.started = time.monotonic()
        say(f"compiling {setup['controller']}'s kernels ({setup['law_kernel']}, compensation "
            f"{setup['compensation']}) while the nodes import: about 3 s from numba's cache, 30 s or "
            "more the first time")
        self.process = subprocess.Popen([sys.executable, "-m", __name__, json.dumps(dict(setup))],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    def wait(self) -> None:
        """Until the child is done; RigError if it failed or outlasted ``WARM_UP_TIMEOUT``."""
        name = self.setup["controller"]
        left = max(0.0, self.started + WARM_UP_TIMEOUT - time.monotonic())
        try:
            _, err = self.process.communicate(timeout=left)
        except subprocess.TimeoutExpired:
            self.cancel()
            raise RigError(f"compiling {name}'s kernels took more than {WARM_UP_TIMEOUT:g} s") from None
        except BaseException:  # Ctrl-C: no compile left behind
            self.cancel()
            raise
        if self.process.returncode != 0:
            last = (err.strip().splitlines() or ["no output"])[-1]
            raise RigError(f"compiling {name}'s kernels failed (exit {self.process.returncode}): {last}")
        _warmed.add(self.key)
        self.say(f"compiled in {time.monotonic() - self.started:.1f} s")

    def cancel(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


def start(setup: Mapping[str, Any] | None, say: Progress) -> WarmUp | None:
    """Start compiling the law set-up ``setup`` (``kernel_setup``, as ``RunPlan.law_kernels``
    holds it) in a child process, unless this process had it compiled already; None: nothing to do."""
    if setup is None:
        return None
    key = tuple(setup[k] for k in KERNEL_KEYS)
    return None if key in _warmed else WarmUp(setup, key, say)


def _compile(setup: Mapping[str, Any]) -> None:
    from quarter_car_plant.parameters import PlantParameters
    from suspension_controllers.controller_node import build_law, warm_up_law

    period = 1.0 / float(setup["rate_hz"])
    law = build_law(str(setup["controller"]), dict(setup), PlantParameters(), str(setup["gain_set"]), period)
    warm_up_law(law, period)


if __name__ == "__main__":
    _compile(json.loads(sys.argv[1]))
