"""The pure core's annotations say what a value is: ``Any`` in under 5 % of them, per package.

An annotation is a function argument's, a return's or an annotated assignment's (string
annotations parsed too); one containing the name ``Any`` anywhere (``dict[str, Any]``) counts.
The nodes are not the pure core (rclpy's surface is untyped). ``python tests/packaging/test_core_types.py``
prints the counts.
"""

from __future__ import annotations

import ast
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
# the core packages held to the limit
CORE_PACKAGES = ("quarter_car_plant", "road_profile", "suspension_controllers", "suspension_sim")
# ... and under mypy's disallow_any_explicit as a whole package; suspension_controllers only module by
# module (pyproject.toml), since LawEvaluation's law-specific ``aux`` is Any
STRICT_ANY_PACKAGES = ("quarter_car_plant", "road_profile", "suspension_sim")
NODE_MODULES = {"plant_node", "road_node", "controller_node"}
MAX_ANY_SHARE = 0.05


def _annotations(tree: ast.AST) -> list[ast.expr]:
    found: list[ast.expr] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            args = [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]
            found += [arg.annotation for arg in args if arg is not None and arg.annotation is not None]
            if node.returns is not None:
                found.append(node.returns)
        elif isinstance(node, ast.AnnAssign):
            found.append(node.annotation)
    return found


def _mentions_any(annotation: ast.expr) -> bool:
    if isinstance(annotation, ast.Constant) and isinstance(annotation.value, str):
        try:
            annotation = ast.parse(annotation.value, mode="eval").body
        except SyntaxError:
            return False
    return any(
        (isinstance(n, ast.Name) and n.id == "Any") or (isinstance(n, ast.Attribute) and n.attr == "Any")
        for n in ast.walk(annotation)
    )


def pure_modules(package: str) -> list[Path]:
    """The package's modules without its nodes."""
    return [m for m in sorted((SRC / package / package).rglob("*.py")) if m.stem not in NODE_MODULES]


def any_counts(path: Path) -> tuple[int, int]:
    """(annotations containing Any, all annotations) of one module."""
    annotations = _annotations(ast.parse(path.read_text(encoding="utf-8"), str(path)))
    return sum(_mentions_any(a) for a in annotations), len(annotations)


def package_counts(package: str) -> dict[str, tuple[int, int]]:
    """Module name -> (annotations containing Any, all annotations) over the package's pure modules."""
    return {
        f"{package}." + ".".join(m.relative_to(SRC / package / package).with_suffix("").parts): any_counts(m)
        for m in pure_modules(package)
    }


def test_the_counter_finds_any_where_it_is_written() -> None:
    tree = ast.parse("def f(x: Any, y: 'dict[str, typing.Any]', z: float) -> list[Any]:\n"
                     "    w: int = 0\n")
    annotations = _annotations(tree)
    assert len(annotations) == 5
    assert [_mentions_any(a) for a in annotations] == [True, True, False, True, False]


@pytest.mark.parametrize("package", CORE_PACKAGES)
def test_any_is_in_under_5_percent_of_a_core_package_annotations(package: str) -> None:
    counts = package_counts(package)
    with_any = sum(c[0] for c in counts.values())
    total = sum(c[1] for c in counts.values())
    assert total > 50, f"{package}: only {total} annotations found (is the counter looking at src/?)"
    worst = sorted(((c[0], name) for name, c in counts.items() if c[0]), reverse=True)[:5]
    assert with_any < MAX_ANY_SHARE * total, (
        f"{package}: Any in {with_any} of {total} annotations ({100 * with_any / total:.1f} %, limit "
        f"{100 * MAX_ANY_SHARE:g} %); most in {worst}"
    )


def _explicit_any_overrides() -> tuple[list[str], set[str]]:
    """(patterns with disallow_any_explicit = true, modules with it false) of pyproject.toml."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    strict: list[str] = []
    excepted: set[str] = set()
    for override in config["tool"]["mypy"]["overrides"]:
        modules = override["module"] if isinstance(override["module"], list) else [override["module"]]
        if override.get("disallow_any_explicit") is True:
            strict += modules
        elif override.get("disallow_any_explicit") is False:
            excepted |= set(modules)
    return strict, excepted


@pytest.mark.parametrize("package", STRICT_ANY_PACKAGES)
def test_mypy_forbids_explicit_any_in_every_core_module_that_has_none(package: str) -> None:
    """The override covers the package; its exceptions are exactly the modules still using Any
    (a module that lost its last Any leaves the list, so the check catches a new one)."""
    strict, excepted = _explicit_any_overrides()
    assert f"{package}.*" in strict, f"pyproject.toml: {package}.* is not under disallow_any_explicit"
    using_any = {name for name, (n, _) in package_counts(package).items() if n}
    listed = {m for m in excepted if m.startswith(package + ".")}
    nodes = {f"{package}.{m}" for m in NODE_MODULES}
    free = sorted(listed - nodes - using_any)
    assert not free, f"excepted from disallow_any_explicit but free of Any (remove them): {free}"
    unlisted = using_any - listed
    assert not unlisted, f"modules with Any not in the exception list (mypy would fail): {sorted(unlisted)}"


if __name__ == "__main__":
    for name in CORE_PACKAGES:
        c = package_counts(name)
        n, total = sum(v[0] for v in c.values()), sum(v[1] for v in c.values())
        print(f"{name}: Any in {n} of {total} annotations ({100 * n / total:.1f} %)")
        for module, (m, t) in sorted(c.items()):
            if m:
                print(f"  {module}: {m}/{t}")
    sys.exit(0)
