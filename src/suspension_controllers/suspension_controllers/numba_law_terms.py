"""The generated term sets compiled for floats, bit for bit: the ``terms`` (``values.TermSets``)
the compiled law step passes its laws.

``generated_laws_compiled`` is the generator's numba twin of ``generated_laws`` (the same
expressions, Python's float power through ``libm_pow``); each of its term sets is compiled here
under its own name. A module, so that numba resolves ``terms.backstepping_terms`` while it
compiles (a function passed as a value would be a Python object pointer, which keeps numba from
caching the code that holds it). Imported only by the compiled law path.
"""

import numba

from suspension_controllers import generated_laws_compiled

_inner = numba.njit(fastmath=False, error_model="numpy")

backstepping_terms = _inner(generated_laws_compiled.backstepping_terms)
immersion_invariance_terms = _inner(generated_laws_compiled.immersion_invariance_terms)
