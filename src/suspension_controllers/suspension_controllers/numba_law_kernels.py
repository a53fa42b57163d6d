"""numba loops over batch members for the generated law terms (``compiled_law_terms`` wraps them).

Imported only when a batch uses them (numba takes ~0.4 s to import). The generated functions
are compiled as they are, on floats, with the plant parameters and gains as named tuples;
each loop calls one for every member. No fast-math, so the operations are the numpy path's,
except integer powers (``x**3``), which numba multiplies out and numpy takes from pow(): the
results agree up to the last bits (3e-14 relative measured).
"""

import numba
import numpy as np

from suspension_controllers import generated_laws

# cache=True: compiled once per source version, then loaded from __pycache__
_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")

_backstepping_terms = _jit(generated_laws.backstepping_terms)
_immersion_invariance_terms = _jit(generated_laws.immersion_invariance_terms)


@_jit
def backstepping_terms(x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g):
    out = np.empty((7, x1.shape[0]))
    for j in range(x1.shape[0]):
        terms = _backstepping_terms(x1[j], x2[j], x3[j], x4[j], x5[j], xb[j], w2[j], theta[j],
                                    phi0[j], phi1[j], phi2[j], phi3[j], p, g)
        for i in range(7):
            out[i, j] = terms[i]
    return out


@_jit
def immersion_invariance_terms(x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g):
    out = np.empty((2, x1.shape[0]))
    for j in range(x1.shape[0]):
        terms = _immersion_invariance_terms(x1[j], x2[j], x3[j], x4[j], x5[j], xb[j], w2[j], theta[j],
                                            phi0[j], phi1[j], phi2[j], phi3[j], p, g)
        for i in range(2):
            out[i, j] = terms[i]
    return out
