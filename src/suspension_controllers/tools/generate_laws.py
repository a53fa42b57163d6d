"""Generate ``suspension_controllers/generated_laws.py``: the L(.) derivatives of the laws.

The backstepping and I&I laws need time derivatives of their own stabilising functions along
the known vector field with r = 0 (docs/model.md section 3): L(h) = sum over x1..x5, xb of dh/dx_i f_i.
Written by hand they run to hundreds of terms, so they are derived here with sympy and printed
as plain Python with common-subexpression elimination (CSE). The output is checked in;
``tests/suspension_controllers/test_generated_laws.py`` regenerates it and requires a byte-identical file.

It also writes ``suspension_controllers/generated_laws_compiled.py``, the same functions for
numba (``numba_law_terms``, the compiled law step's terms): the module's syntax tree with every ``a ** n``
replaced by ``python_float_pow(a, float(n))``, which is what CPython computes for ``a ** n`` on a
float, where numba would multiply the power out and differ in the last bit (``libm_pow``).

Usage (from the repository root)::

    python src/suspension_controllers/tools/generate_laws.py          # rewrite the module
    python src/suspension_controllers/tools/generate_laws.py --check  # exit 1 if it is stale

The symbolic definitions below must stay term-for-term the same as the hand-written
assembly in ``filter_target.py`` and ``backstepping.py`` / ``immersion_invariance.py``; the
error-dynamics tests (docs/model.md section 11) fail when they differ.

phi(zeta) is piecewise; it enters only through phi, phi', phi'', phi''' evaluated by
``filter_target.phi_derivatives``, so the generated expressions are polynomial/rational in
their inputs and run unchanged on floats and on numpy arrays. Should a generated expression
ever contain |.|, sgn, sqrt or a Piecewise, the printer emits ``ops.fabs``, ``ops.sign``,
``ops.sqrt`` and ``ops.where`` (the ``quarter_car_plant.elementwise`` style) and the function
takes an ``ops`` argument.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

OUTPUT = Path(__file__).resolve().parents[1] / "suspension_controllers" / "generated_laws.py"
COMPILED_OUTPUT = OUTPUT.with_name("generated_laws_compiled.py")

# --- symbols -------------------------------------------------------------------------------

x1, x2, x3, x4, x5, xb = sp.symbols("x1 x2 x3 x4 x5 xb", real=True)
w2 = sp.Symbol("w2", real=True)  # x5' used by the law: -beta x5 - theta s + gamma q
theta = sp.Symbol("theta", real=True)  # the theta the law uses (nominal, estimate)
phi_syms = sp.symbols("phi0 phi1 phi2 phi3", real=True)

PLANT = ("m_b", "m_us", "k_a", "c_a", "k_t", "beta", "gamma", "area", "mu")
GAINS = ("eps0", "kappa1", "c1", "c2", "c3", "b3")
m_b, m_us, k_a, c_a, k_t, beta, gamma, area, mu = sp.symbols(PLANT, positive=True)
eps0, kappa1, c1, c2, c3, b3 = sp.symbols(GAINS, positive=True)


class Phi3(sp.Function):
    """phi'''(zeta). phi'''' is not continuous and never needed: differentiating is an error."""

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        raise NotImplementedError("a law needs phi''''; phi is only C^3 (docs/model.md section 3)")


class Phi2(sp.Function):
    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return Phi3(self.args[0])


class Phi1(sp.Function):
    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return Phi2(self.args[0])


class Phi0(sp.Function):
    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return Phi1(self.args[0])


# --- the laws, symbolically (docs/model.md sections 3-5) --------------------------------------------

zeta = x1 - x3
s = x2 - x4
e = eps0 + kappa1 * Phi0(zeta)
e_prime = kappa1 * Phi1(zeta)  # de/dzeta
z1 = x1 - xb
alpha1 = -c1 * z1 - e * zeta
z2 = x2 - alpha1
f_d = k_a * zeta + c_a * s + m_b * (
    -(c1 + c2) * z2 + (c1**2 - 1 + c1 * e) * z1 - e * s - e_prime * s * zeta
)

# the known vector field with r = 0, over the coordinates L(.) differentiates along
FIELD = (
    (x1, x2),
    (x2, (-k_a * zeta - c_a * s + area * x5) / m_b),
    (x3, x4),
    (x4, (k_a * zeta + c_a * s - k_t * x3 - area * x5) / m_us),
    (x5, w2),
    (xb, -e * (xb - x3)),
)


def lie(h: sp.Expr) -> sp.Expr:
    """L(h): time derivative of h along FIELD."""
    return sp.Add(*(sp.diff(h, v) * f for v, f in FIELD))


lie_fd = lie(f_d)
dfd_dx4 = sp.diff(f_d, x4)
dfd_dxb = sp.diff(f_d, xb)

# backstepping step 3 (section 4)
z3 = mu * (x5 - f_d / area)
h3 = -(mu / area) * (k_t / m_us) * dfd_dx4
alpha3 = (
    (-c3 * z3 - (area / (mu * m_b)) * z2 - b3 * h3**2 * z3) / (mu * gamma)
    + (beta * x5 + theta * s) / gamma
    + lie_fd / (area * gamma)
)

# I&I (section 5): u_a = F_d
u_b = (theta / gamma) * s + (beta * f_d + lie_fd) / (gamma * area)

# name -> (docstring, outputs, arguments)
STATE_ARGS = (x1, x2, x3, x4, x5, xb)
FUNCTIONS = {
    "backstepping_terms": (
        "L(F_d), dF_d/dx4, dF_d/dxb, L(alpha3), dalpha3/dx4, dalpha3/dx5, dalpha3/dxb "
        "(docs/model.md sections 3-4, 7).",
        (
            ("lie_fd", lie_fd),
            ("dfd_dx4", dfd_dx4),
            ("dfd_dxb", dfd_dxb),
            ("lie_alpha3", lie(alpha3)),
            ("dalpha3_dx4", sp.diff(alpha3, x4)),
            ("dalpha3_dx5", sp.diff(alpha3, x5)),
            ("dalpha3_dxb", sp.diff(alpha3, xb)),
        ),
    ),
    "immersion_invariance_terms": (
        "L(u_a) = L(F_d) and L(u_b) (docs/model.md section 5).",
        (
            ("lie_ua", lie_fd),
            ("lie_ub", lie(u_b)),
        ),
    ),
}
ARGS = (*STATE_ARGS, w2, theta, *phi_syms)
PHI_SUBS = {cls(zeta): sym for cls, sym in zip((Phi0, Phi1, Phi2, Phi3), phi_syms)}


# --- printing ------------------------------------------------------------------------------


class ElementwisePrinter(PythonCodePrinter):
    """Python source that works on floats and arrays: functions go through ``ops``."""

    def __init__(self) -> None:
        super().__init__({"standard": "python3", "fully_qualified_modules": False})
        self.uses_ops = False

    def _ops(self, name: str, *args: sp.Expr) -> str:
        self.uses_ops = True
        return f"ops.{name}({', '.join(self._print(a) for a in args)})"

    def _print_Abs(self, expr: sp.Abs) -> str:
        return self._ops("fabs", expr.args[0])

    def _print_sign(self, expr: sp.sign) -> str:
        return self._ops("sign", expr.args[0])

    def _print_Piecewise(self, expr: sp.Piecewise) -> str:
        (value, cond), *rest = expr.args
        if not rest:
            return self._print(value)
        return self._ops("where", cond, value, sp.Piecewise(*rest))

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp == sp.S.Half:
            return self._ops("sqrt", expr.base)
        return super()._print_Pow(expr, rational)

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Function(self, expr: sp.Function) -> str:
        raise TypeError(f"no elementwise printing for {expr.func}")


def render_function(name: str, doc: str, outputs: tuple[tuple[str, sp.Expr], ...]) -> str:
    exprs = [expr.subs(PHI_SUBS) for _, expr in outputs]
    for (label, _), expr in zip(outputs, exprs):
        leftover = expr.atoms(sp.Function) - expr.atoms(sp.Abs, sp.sign, sp.Piecewise)
        if leftover:
            raise RuntimeError(f"{name}.{label} still contains {leftover}")
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="canonical")
    printer = ElementwisePrinter()
    body = [f"    {sym} = {printer.doprint(val)}" for sym, val in replacements]
    results = [printer.doprint(expr) for expr in reduced]
    used = set().union(*(expr.free_symbols for expr in exprs))
    names = {str(sym) for sym in used}
    plant = [n for n in PLANT if n in names]
    gains = [n for n in GAINS if n in names]
    args = ", ".join(str(a) for a in ARGS)
    ops_arg = ", ops" if printer.uses_ops else ""
    lines = [
        f"def {name}({args}, p, g{ops_arg}):",
        f'    """{doc}',
        "",
        "    p: plant parameters the law believes; g: gains. Returns"
        f" ({', '.join(label for label, _ in outputs)}).",
        '    """',
        *(f"    {n} = p.{n}" for n in plant),
        *(f"    {n} = g.{n}" for n in gains),
        *body,
        "    return (",
        *(f"        {r}," for r in results),
        "    )",
    ]
    return "\n".join(lines) + "\n"


HEADER = '''"""GENERATED by src/suspension_controllers/tools/generate_laws.py (sympy, CSE). Do not edit.

L(.) derivatives of the stabilising functions of the backstepping and I&I laws along the known
vector field with r = 0 (docs/model.md sections 3-5). Arguments: state x1..x5 [SI, x5 in Pa], filter
state xb [m], w2 = x5' the law assumes [Pa/s], theta [Pa/m], phi0..phi3 = phi(zeta) and its
first three derivatives (filter_target.phi_derivatives), p plant parameters, g gains.
Floats or numpy arrays alike.
"""

# ruff: noqa
'''


def render() -> str:
    parts = [HEADER]
    for name, (doc, outputs) in FUNCTIONS.items():
        parts.append("\n\n" + render_function(name, doc, outputs))
    return "".join(parts)


COMPILED_HEADER = '''"""GENERATED by src/suspension_controllers/tools/generate_laws.py. Do not edit.

The functions of generated_laws.py for numba only (suspension_controllers.numba_law_terms compiles
them for the compiled law step): the same syntax tree, operation for operation, with every ``a ** n`` written
``python_float_pow(a, float(n))``, CPython's float power (libm_pow), so the compiled terms equal
the Python ones bit for bit. Not callable from Python (python_float_pow is numba code).
"""

# ruff: noqa

from suspension_controllers.libm_pow import python_float_pow
'''


class _PowToCall(ast.NodeTransformer):
    """``a ** n`` (n an integer literal, possibly negative) -> ``python_float_pow(a, float(n))``."""

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        if not isinstance(node.op, ast.Pow):
            return node
        exponent = ast.literal_eval(node.right)  # the printer writes integer literals, e.g. (-2)
        if not isinstance(exponent, int):
            raise TypeError(f"the compiled terms expect integer powers, got {ast.unparse(node)}")
        name = ast.Name("python_float_pow", ast.Load())
        call = ast.Call(name, [node.left, ast.Constant(float(exponent))], [])
        return ast.copy_location(call, node)


def render_compiled(python_text: str) -> str:
    """generated_laws_compiled.py from the text of generated_laws.py (see the module doc)."""
    tree = ast.parse(python_text)
    functions = [node for node in tree.body if isinstance(node, ast.FunctionDef)]
    for function in functions:
        function.body = [stmt for stmt in function.body  # the docstring stays with the Python module
                         if not (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant))]
    module = ast.fix_missing_locations(_PowToCall().visit(ast.Module(functions, type_ignores=[])))
    return COMPILED_HEADER + "\n\n" + ast.unparse(module) + "\n"


def outputs() -> dict[Path, str]:
    """Every file the generator writes, with its text."""
    text = render()
    return {OUTPUT: text, COMPILED_OUTPUT: render_compiled(text)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare with the checked-in file")
    args = parser.parse_args(argv)
    stale = 0
    for path, text in outputs().items():
        if args.check:
            current = path.read_text() if path.exists() else ""
            if current != text:
                print(f"{path} is stale: run {Path(__file__).name}", file=sys.stderr)
                stale = 1
            else:
                print(f"{path} is up to date")
            continue
        path.write_text(text)
        print(f"wrote {path} ({len(text.splitlines())} lines)")
    return stale


if __name__ == "__main__":
    sys.exit(main())
