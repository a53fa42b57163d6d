"""One source per fact: one parameter schema type, shared node rows declared once, topic names
from ``rig_topics`` only. Each test reads the source (ast), so a second copy fails where it appears."""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest

from parameter_schema.spec import ParamSpec
from rig_runtime import rig_topics
from rig_runtime.common_parameters import COMMON_ROWS

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
SCHEMA_MODULE = SRC / "parameter_schema" / "parameter_schema" / "spec.py"
COMMON_MODULE = SRC / "rig_runtime" / "rig_runtime" / "common_parameters.py"
TOPICS_MODULE = SRC / "rig_runtime" / "rig_runtime" / "rig_topics.py"
# stands for a controller written outside the project: rclpy and the messages only, no rig package
# (tests/packaging/test_architecture.py), so it spells the contract's topic names itself
OUTSIDE_EXAMPLE = SRC / "example_external_controller"
# the fields that make a class a parameter schema: a unit beside a default, a bound or choices
SCHEMA_FIELDS = {"default", "minimum", "maximum", "choices", "constraint"}


@functools.cache
def _modules() -> tuple[Path, ...]:
    return tuple(sorted(SRC.rglob("*.py")))


@functools.cache
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), str(path))


def _class_fields(node: ast.ClassDef) -> set[str]:
    return {s.target.id for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}


def _call_name(node: ast.Call) -> str:
    func = node.func
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""


def test_there_is_one_parameter_schema_type() -> None:
    found = []
    for path in _modules():
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ClassDef):
                fields = _class_fields(node)
                if "unit" in fields and fields & SCHEMA_FIELDS:
                    found.append(f"{path.relative_to(REPO)}:{node.lineno} class {node.name}")
            # a dataclass field's unit or doc kept in raw metadata instead of its spec (spec_field)
            if isinstance(node, ast.Call) and _call_name(node) == "field":
                for keyword in node.keywords:
                    if keyword.arg == "metadata" and isinstance(keyword.value, ast.Dict):
                        keys = {k.value for k in keyword.value.keys if isinstance(k, ast.Constant)}
                        if keys & {"unit", "doc"}:
                            where = f"{path.relative_to(REPO)}:{node.lineno}"
                            found.append(f"{where} field(metadata={sorted(keys)})")
    expected = f"{SCHEMA_MODULE.relative_to(REPO)}:{_class_line(SCHEMA_MODULE, 'ParamSpec')} class ParamSpec"
    assert found == [expected], f"a parameter schema besides parameter_schema.spec.ParamSpec: {found}"


def _class_line(path: Path, name: str) -> int:
    return next(n.lineno for n in ast.walk(_tree(path)) if isinstance(n, ast.ClassDef) and n.name == name)


def test_no_node_table_declares_a_shared_row_itself() -> None:
    shared = {row.name for row in COMMON_ROWS}
    declared = []
    for path in _modules():
        if path == COMMON_MODULE:
            continue
        for node in ast.walk(_tree(path)):
            if (isinstance(node, ast.Call) and _call_name(node) == "ParamSpec" and node.args
                    and isinstance(node.args[0], ast.Constant) and node.args[0].value in shared):
                declared.append(f"{path.relative_to(REPO)}:{node.lineno} {node.args[0].value}")
    assert not declared, f"shared rows declared outside rig_runtime.common_parameters: {declared}"


def _node_tables() -> dict[str, tuple[ParamSpec, ...]]:
    from suspension_rig.parameter_docs import BAG_NODES
    from suspension_rig.scenario import NODES, node_specs

    tables = {node: tuple(node_specs(node).values()) for node in NODES}
    tables.update(BAG_NODES)
    return tables


def test_every_node_takes_the_shared_rows_as_declared() -> None:
    prototypes = {row.name: row for row in COMMON_ROWS}
    users: dict[str, list[str]] = {name: [] for name in prototypes}
    for node, table in _node_tables().items():
        for spec in table:
            row = prototypes.get(spec.name)
            if row is None:
                continue
            users[spec.name].append(node)
            # what a node may say for itself: its default, its minimum (0 = follow the plant), its text
            same = ("unit", "kind", "maximum", "exclusive_minimum", "read_only", "choices")
            assert {a: getattr(spec, a) for a in same} == {a: getattr(row, a) for a in same}, \
                (node, spec.name)
            assert spec.description, (node, spec.name)
    # shared: each row serves more than one node (else it belongs in that node's table)
    assert all(len(nodes) >= 2 for nodes in users.values()), users


def _topic_names() -> list[str]:
    names = {value for value in vars(rig_topics).values() if isinstance(value, str) and value.startswith("/")}
    assert {rig_topics.PLANT_STATE, rig_topics.ROAD, rig_topics.RUN_VERDICT} <= names
    return sorted(names, key=len, reverse=True)


def _docstrings(tree: ast.Module) -> set[int]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                found.add(id(first.value))
    return found


def test_no_source_file_spells_a_rig_topic_name() -> None:
    # a topic name in any string of the code (a literal, a part of an f-string), docstrings aside
    topic = re.compile(r"(?<![\w/.:-])(" + "|".join(map(re.escape, _topic_names())) + r")(?![\w/])")
    spelled = []
    for path in _modules():
        if path == TOPICS_MODULE or OUTSIDE_EXAMPLE in path.parents:
            continue
        tree = _tree(path)
        docstrings = _docstrings(tree)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
                    and topic.search(node.value)):
                spelled.append(f"{path.relative_to(REPO)}:{node.lineno} {node.value[:60]!r}")
    assert not spelled, f"topic names spelled outside rig_runtime.rig_topics: {spelled}"


@pytest.mark.parametrize("text, found", [('"/plant/state"', True), ('f"{x} on /road, late"', True),
                                         ('"/plant/state/sampled"', True), ('"/roadmap"', False),
                                         ('"bags/plant/state"', False)])
def test_the_topic_check_sees_a_topic_in_a_string(text: str, found: bool) -> None:
    topic = re.compile(r"(?<![\w/.:-])(" + "|".join(map(re.escape, _topic_names())) + r")(?![\w/])")
    strings = [n.value for n in ast.walk(ast.parse(text)) if isinstance(n, ast.Constant)]
    assert any(topic.search(s) for s in strings) is found


def test_no_module_gives_a_rig_topic_a_second_name() -> None:
    # ``VERDICT_TOPIC = RUN_VERDICT``: two names for one topic, which then drift apart
    constants = {name for name, value in vars(rig_topics).items()
                 if isinstance(value, str) and value.startswith("/")}
    aliases = []
    for path in _modules():
        if path == TOPICS_MODULE:
            continue
        for node in _tree(path).body:
            value = node.value if isinstance(node, ast.Assign) else None
            if isinstance(value, ast.Name) and value.id in constants:
                aliases.append(f"{path.relative_to(REPO)}:{node.lineno} = {value.id}")
    assert not aliases, f"module-level second names of rig topics: {aliases}"
