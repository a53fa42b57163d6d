"""Any policy (a callable from the measured state to a valve command) as a law.

    MyPolicyLaw = policy_law("my_policy", load_my_network())   # in the plugin's module
    # setup.py: entry_points={"suspension_controllers.laws": ["my_policy = my_pkg.law:MyPolicyLaw"]}

The policy gets the observation of ``suspension_sim.gym_env.SuspensionEnv``: the measured state
x_k as a float64 array of shape (6,), SI (x5 in Pa), and returns u_k [V] (a float or an array of
one element). So a policy trained in the environment runs unchanged in the graph, in campaigns
and in ``rig score``. On a batch it is called once per plant. The law has no internal state, no
gains and no estimate (theta is the nominal alpha A); it reports xb = x3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar, Sequence

import numpy as np

from quarter_car_plant.elementwise import Ops
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import ControllerGains
from suspension_controllers.values import Batch, Value

Policy = Callable[[Batch], object]


@dataclass(frozen=True)
class PolicyGains(ControllerGains):
    """A policy law has no gains (its parameters live in the policy)."""


class PolicyLaw(FilterlessController):
    """u = policy(x); subclass it with ``policy_law``."""

    name = "policy"
    error_names = ()
    gains_type = PolicyGains
    policy: ClassVar[Policy]

    def evaluate(self, x: Sequence[Value], xb: Value, estimator: Value, ops: Ops) -> LawEvaluation:
        policy = type(self).policy
        if isinstance(x[0], np.ndarray):  # a batch: one call per plant
            states = np.stack([np.asarray(c, dtype=float) for c in x], axis=1)
            u: Value = np.array([float(np.asarray(policy(row)).reshape(-1)[0]) for row in states])
        else:
            u = float(np.asarray(policy(np.array(x, dtype=np.float64))).reshape(-1)[0])
        return LawEvaluation(u, (), estimator, None)


def policy_law(name: str, policy: Policy) -> type[PolicyLaw]:
    """A law class named ``name`` that runs ``policy`` (register it under the same entry-point name)."""
    if not callable(policy):
        raise TypeError(f"policy must be callable (observation -> command), got {policy!r}")
    return type(f"PolicyLaw_{name}", (PolicyLaw,), {"name": name, "policy": staticmethod(policy),
                                                    "__module__": getattr(policy, "__module__", __name__)})
