"""The package map of docs/architecture.md holds: sizes, dependency direction, the pure core, test layout."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
TESTS = REPO / "tests"
PACKAGES = sorted(p.parent.name for p in SRC.glob("*/setup.py"))
# Modules that may import rclpy: the nodes and the runtime they share; everything else in these
# packages is the pure core (docs/architecture.md, "Pure core, thin nodes").
NODE_MODULES = {"plant_node", "road_node", "controller_node", "ros_runtime", "peer_parameters"}
PURE_PACKAGES = ("quarter_car_plant", "road_profile", "suspension_controllers", "suspension_sim")
# benchmarks: the reporting functions of the scripts in benchmarks/ (not a package)
TEST_FOLDERS = {*PACKAGES, "integration", "packaging", "helpers", "benchmarks"}


def _modules(package: str) -> list[Path]:
    return sorted((SRC / package / package).rglob("*.py"))


def _rig_imports(path: Path) -> set[str]:
    """The rig packages a module imports (top-level names), lazy imports included."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found & set(PACKAGES)


def _declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text.strip() for tag in ("depend", "exec_depend") for e in root.iter(tag) if e.text}


def test_no_package_holds_more_than_a_third_of_the_package_lines() -> None:
    lines = {p: sum(len(f.read_text().splitlines()) for f in (SRC / p).rglob("*.py")) for p in PACKAGES}
    total = sum(lines.values())
    biggest = max(lines, key=lines.__getitem__)
    assert lines[biggest] <= total / 3, f"{biggest} holds {lines[biggest]} of {total} lines: {lines}"


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_rig_packages_its_package_xml_declares(package: str) -> None:
    allowed = _declared(package) | {package}
    for module in _modules(package):
        extra = _rig_imports(module) - allowed
        assert not extra, f"{module.relative_to(REPO)} imports {sorted(extra)}, not in {package}/package.xml"


def test_nothing_outside_the_command_line_imports_it() -> None:
    cli = SRC / "suspension_rig" / "suspension_rig" / "cli"
    for package in PACKAGES:
        for module in _modules(package):
            if cli in module.parents:
                continue
            tree = ast.parse(module.read_text())
            names = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
            names += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            cli_imports = [n for n in names if f"{n}.".startswith("suspension_rig.cli.")]
            assert not cli_imports, f"{module.relative_to(REPO)} imports the command line"


def test_the_pure_core_and_the_offline_side_import_no_rclpy() -> None:
    modules = [
        f"{package}." + ".".join(m.relative_to(SRC / package).with_suffix("").parts[1:])
        for package in (*PURE_PACKAGES, "rig_runtime")
        for m in _modules(package)
        if m.stem not in NODE_MODULES and m.stem != "__init__"
    ]
    assert len(modules) > 40
    # a fresh interpreter: this test process may have imported rclpy for other tests
    code = ("import importlib, json, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module(name)\n"
            "    if 'rclpy' in sys.modules:\n"
            "        print(json.dumps(name)); break\n"
            "else:\n"
            "    print(json.dumps(None))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         check=True)
    culprit = json.loads(out.stdout.strip().splitlines()[-1])
    assert culprit is None, f"importing {culprit} imports rclpy"


def test_every_test_sits_under_the_folder_of_what_it_tests() -> None:
    misplaced = [str(t.relative_to(REPO)) for t in TESTS.rglob("test_*.py")
                 if t.parent == TESTS or t.relative_to(TESTS).parts[0] not in TEST_FOLDERS]
    assert not misplaced, (f"tests outside tests/<package>/, tests/integration/, tests/packaging/, "
                           f"tests/benchmarks/: {misplaced}")
    names = [t.name for t in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), "test module names must be unique (pytest's rootdir import mode)"


def test_the_example_controller_imports_only_rclpy_and_the_messages() -> None:
    """It stands for a controller from outside the project: no rig package, no numpy."""
    allowed = {"rclpy", "suspension_interfaces", "example_external_controller", *sys.stdlib_module_names}
    for module in _modules("example_external_controller"):
        tree = ast.parse(module.read_text())
        names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module.split(".")[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom) and n.module and n.level == 0}
        assert names <= allowed, f"{module.relative_to(REPO)} imports {sorted(names - allowed)}"
