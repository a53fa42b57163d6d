"""``elementwise.SCALAR`` as numba functions: the ``ops`` the compiled law step passes its laws.

A module, not a named tuple of functions: numba resolves ``ops.fabs`` on a module while it
compiles and passes the module itself as nothing at run time, where a tuple of dispatchers would
be a tuple of Python object pointers (which also keeps numba from caching the code). Each
function does on a float what ``SCALAR``'s does, bit for bit (``tests/suspension_controllers/
test_law_kernel.py``). ``ops or ops_for(x)`` (servovalve) needs the truth of a module, which numba
does not define: it is True here, as in Python.

Imported only by the compiled law path (numba takes ~0.4 s to import).
"""

import math

import numba
from numba import types
from numba.extending import overload

_inner = numba.njit(fastmath=False, error_model="numpy")


@overload(bool)
def _module_truth(value):
    if isinstance(value, types.Module):
        return lambda value: True
    return None


@_inner
def sign(v):
    # elementwise._sign: sgn(0) = 0
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_inner
def where(cond, a, b):
    return a if cond else b


@_inner
def minimum(a, b):
    # Python's min(a, b): b only if b < a
    return b if b < a else a


@_inner
def maximum(a, b):
    # Python's max(a, b): b only if b > a
    return b if b > a else a


@_inner
def sqrt(v):
    return math.sqrt(v)


@_inner
def fabs(v):
    return math.fabs(v)


@_inner
def exp(v):
    return math.exp(v)


@_inner
def copysign(a, b):
    return math.copysign(a, b)


@_inner
def any(v):  # noqa: A001 - the name of the Ops field
    return bool(v)
