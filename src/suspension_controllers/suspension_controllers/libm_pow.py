# mypy: disable-error-code="call-arg, var-annotated, no-untyped-call"
# (numba intrinsics are called from jitted code without their typing context, and llvmlite is
# untyped: the checker sees neither the way numba does)
"""Python's float power inside numba code, bit for bit: the C library's pow(), called opaquely.

Python evaluates ``x ** 2`` on a float as C ``pow(x, 2.0)`` (CPython's float_pow, after its special
cases). numba multiplies an integer power out (``x * x * x``) and, for a float exponent, emits
LLVM's pow intrinsic, which LLVM rewrites to ``x * x`` when the exponent is the constant 2.0. Both
differ from pow() in the last bit for some x (measured: ``x ** 2`` in 1 of ~1200 random x, ``x ** 3``
in 3 of 4). ``python_float_pow`` calls the process's own libm pow through a symbol LLVM does not
know (``suspension_libm_pow``, registered with llvmlite at import), so no rewrite applies, and
takes CPython's route for a negative base with an integer exponent (pow of |x|, negated for an
odd exponent). Python raises ZeroDivisionError for ``0.0 ** -n`` and OverflowError where pow()
overflows; here those are inf, as for every other operation in ``error_model="numpy"`` code, and
the callers treat a non-finite command as divergence.

Importing this module imports numba (about 0.4 s); only compiled code paths import it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math

import llvmlite.binding as llvm
import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_SYMBOL = "suspension_libm_pow"


def _libm_pow_address() -> int:
    # The pow() CPython's float ** calls: the C library the interpreter is linked with. ctypes
    # resolves "pow" in the process's global namespace first (CDLL(None)), which is that one.
    for library in (None, ctypes.util.find_library("m")):
        try:
            function = ctypes.CDLL(library).pow
        except (OSError, AttributeError):
            continue
        address = ctypes.cast(function, ctypes.c_void_p).value
        if address:
            return int(address)
    raise ImportError("the C library's pow() was not found (needed for the compiled law step)")


llvm.add_symbol(_SYMBOL, _libm_pow_address())


@intrinsic
def libm_pow(typingctx, x, y):  # type: ignore[no-untyped-def]
    """C pow(x, y) on float64, as an external call LLVM cannot simplify."""
    signature = types.float64(types.float64, types.float64)

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType(), ir.DoubleType()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _SYMBOL)
        base = context.cast(builder, args[0], sig.args[0], types.float64)
        exponent = context.cast(builder, args[1], sig.args[1], types.float64)
        return builder.call(fn, [base, exponent])

    return signature, codegen


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def python_float_pow(x: float, y: float) -> float:
    """``x ** y`` as CPython computes it for a float x and an integer-valued float y."""
    if y == 0.0:
        return 1.0
    if x < 0.0 and math.floor(y) == y:
        result = libm_pow(-x, y)
        # CPython's DOUBLE_IS_ODD_INTEGER, fmod(|y|, 2) == 1 (numba has no math.fmod; for |y| >= 0
        # Python's % is fmod)
        return -result if math.fabs(y) % 2.0 == 1.0 else result
    return libm_pow(x, y)
