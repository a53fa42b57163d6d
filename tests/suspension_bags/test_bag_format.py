"""suspension_bags.bag_format, the stable import for users: it re-exports every public name of the
format's modules (the same objects) and nothing else."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

from suspension_bags import bag_format

# yaml_style is how metadata writes its text, not part of the format's interface.
MODULES = (
    "errors", "definitions", "qos", "metadata", "writer", "reader", "mcap_records", "repair", "fingerprint",
)  # fmt: skip


def _public_names(module_name: str) -> set[str]:
    module = importlib.import_module(f"suspension_bags.{module_name}")
    names: set[str] = set()
    for node in ast.parse(Path(module.__file__).read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return {n for n in names if not n.startswith("_")}


def test_the_facade_re_exports_every_public_name_of_the_format_modules() -> None:
    exported: set[str] = set()
    for module_name in MODULES:
        module = importlib.import_module(f"suspension_bags.{module_name}")
        for name in _public_names(module_name):
            assert getattr(bag_format, name) is getattr(module, name), f"{module_name}.{name}"
            exported.add(name)
    assert set(bag_format.__all__) == exported
