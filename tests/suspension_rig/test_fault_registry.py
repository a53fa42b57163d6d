"""The fault registry of ``suspension_rig.faults``: every check module registered once, in the order of
docs/reliability.md's fault table, each module small. No graph is started here (tests/integration/
test_faults.py runs the faults themselves)."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import suspension_rig.faults as faults
from suspension_rig.faults.settings import Fault

REPO = Path(__file__).resolve().parents[2]
PACKAGE_DIR = Path(faults.__file__).parent
HARNESS = {"settings", "rows", "processes", "bag_reading", "session", "shared_checks"}
CHECK_MODULE_LINES = 200  # about: one fault check (or a tightly related pair) per module
HARNESS_MODULE_LINES = 600


def _submodules() -> dict[str, object]:
    return {m.name: importlib.import_module(f"{faults.__name__}.{m.name}")
            for m in pkgutil.iter_modules(faults.__path__)}


def test_every_check_module_is_registered_once_and_every_fault_runs_a_function() -> None:
    modules = _submodules()
    with_faults = {name for name, module in modules.items() if hasattr(module, "MODULE_FAULTS")}
    registered = [module.__name__.rsplit(".", 1)[-1] for module in faults.CHECK_MODULES]
    assert sorted(registered) == sorted(with_faults), "a check module missing from CHECK_MODULES"
    assert len(set(registered)) == len(registered)
    assert set(modules) == with_faults | HARNESS, "a module that is neither harness nor a check"
    names = [f.name for module in faults.CHECK_MODULES for f in module.MODULE_FAULTS]
    assert len(names) == len(set(names)) == len(faults.FAULTS)
    for name, fault in faults.FAULTS.items():
        assert isinstance(fault, Fault) and fault.name == name
        assert callable(fault.run) and fault.run.__name__ == f"fault_{name}"
        assert fault.run.__module__ in {m.__name__ for m in faults.CHECK_MODULES}


def test_the_matrix_order_is_the_order_of_the_fault_table_in_the_docs() -> None:
    text = (REPO / "docs" / "reliability.md").read_text()
    table = text.split("## The fault table", 1)[1].split("\n\n", 2)[1]
    documented = re.findall(r"^\| `(\w+)`:", table, flags=re.M)
    assert documented == list(faults.FAULTS)


def test_modules_stay_small() -> None:
    for path in sorted(PACKAGE_DIR.glob("*.py")):
        lines = len(path.read_text().splitlines())
        limit = HARNESS_MODULE_LINES if path.stem in HARNESS | {"__init__"} else CHECK_MODULE_LINES
        assert lines <= limit, f"{path.name}: {lines} lines (about {limit} at most)"
