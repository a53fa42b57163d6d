"""generated_laws.py is what tools/generate_laws.py produces now (byte-identical)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import sympy as sp

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "suspension_controllers"
GENERATOR = PACKAGE / "tools" / "generate_laws.py"
GENERATED = PACKAGE / "suspension_controllers" / "generated_laws.py"


@pytest.fixture(scope="module")
def generator():
    spec = importlib.util.spec_from_file_location("generate_laws", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_checked_in_module_is_regenerated_byte_for_byte(generator) -> None:
    assert generator.OUTPUT == GENERATED
    regenerated = generator.render()
    checked_in = GENERATED.read_text()
    assert regenerated == checked_in, f"{GENERATED.name} is stale: run {GENERATOR}"


def test_generated_code_uses_no_module_level_state(generator) -> None:
    """Every generated function reads its constants from p and g, so any parameter set works."""
    text = GENERATED.read_text()
    for number in ("290", "16812", "1.545", "200.0", "0.0125"):
        assert number not in text, f"a parameter value ({number}) is baked into the generated code"


def test_printer_emits_elementwise_ops(generator) -> None:
    """|.|, sgn, sqrt and Piecewise print as ops.* so generated code runs on floats and arrays."""
    x = sp.Symbol("x", real=True)
    printer = generator.ElementwisePrinter()
    text = printer.doprint(sp.Abs(x) + sp.sign(x) * sp.sqrt(x) + sp.Piecewise((x, x > 0), (0, True)))
    assert "ops.fabs(x)" in text and "ops.sign(x)" in text and "ops.sqrt(x)" in text
    assert "ops.where(" in text
    assert printer.uses_ops
