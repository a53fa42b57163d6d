"""The parameter docs follow the nodes' ParamSpec tables: docs/parameters.md is generated from them,
neither the README nor docs/nodes.md describes one by hand (they link to the generated reference),
and every `node.parameter` the docs' prose names exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from suspension_rig.parameter_docs import BAG_NODES, parameter_reference, reference_nodes
from suspension_rig.scenario import NODES, node_specs

REPO = Path(__file__).resolve().parents[2]
ROW = re.compile(r"^\| ([^|]*`[^|]*) \|", re.MULTILINE)


def _documented(path: Path, node: str) -> set[str]:
    """Parameter names in the first column of the tables of ``node``'s section of ``path``."""
    text = path.read_text()
    # a node's section: from a heading (or bold line) naming it to the next heading of its level or
    # above (bold lines count as the lowest level)
    heading = re.compile(r"^(#+ |\*\*)`?(\w*)", re.MULTILINE)
    marks = [(m.start(), len(m.group(1)) - 1 if m.group(1).startswith("#") else 99, m.group(2))
             for m in heading.finditer(text)]
    names: set[str] = set()
    for i, (start, level, name) in enumerate(marks):
        if name != node:
            continue
        end = next((m[0] for m in marks[i + 1:] if m[1] <= level), len(text))
        in_table = False
        for line in text[start:end].splitlines():
            if line.startswith("| parameter |"):
                in_table = True
            elif not line.startswith("|"):
                in_table = False
            elif in_table and (cell := ROW.match(line)):
                names |= set(re.findall(r"`([\w.<>*]+)`", cell.group(1)))
    return names


def _matches(name: str, known: set[str]) -> bool:
    if "<" in name or "*" in name:  # a pattern row: model.<field>, <law>.*
        prefix = re.split(r"[<*]", name, maxsplit=1)[0]
        return any(k.startswith(prefix) for k in known) if prefix else True
    return name in known


def test_docs_parameters_md_is_generated_from_the_tables() -> None:
    assert reference_nodes() == (*NODES, "recorder", "player")
    expected = parameter_reference(list(reference_nodes()))
    actual = (REPO / "docs" / "parameters.md").read_text()
    assert actual == expected, "stale: run ./rig graph params --all --write docs/parameters.md"
    for node, specs in BAG_NODES.items():
        assert f"## {node}\n" in actual and all(f"| `{s.name}` |" in actual for s in specs)


@pytest.mark.parametrize("node", NODES)
def test_the_readme_describes_no_parameter_by_hand(node: str) -> None:
    assert not _documented(REPO / "README.md", node)
    assert "docs/parameters.md" in (REPO / "README.md").read_text()


@pytest.mark.parametrize("node", NODES)
def test_docs_nodes_md_describes_no_parameter_by_hand_and_links_the_reference(node: str) -> None:
    # one description per parameter: the generated reference; docs/nodes.md explains behaviour
    assert not _documented(REPO / "docs" / "nodes.md", node)
    assert f"(parameters.md#{node})" in (REPO / "docs" / "nodes.md").read_text()


@pytest.mark.parametrize("doc", ["docs/nodes.md", "docs/controllers.md", "docs/reliability.md"])
def test_every_parameter_a_doc_names_in_backticks_exists(doc: str) -> None:
    # prose may name parameters as `node.param` (e.g. `plant_node.deadline_fraction`); each must exist
    text = (REPO / doc).read_text()
    unknown = []
    for node in NODES:
        known = set(node_specs(node, "paper"))
        for name in re.findall(rf"`{node}\.(?!py`)([\w.]+)`", text):
            if not _matches(name, known):
                unknown.append(f"{node}.{name}")
    assert not unknown, f"{doc} names parameters that do not exist: {sorted(set(unknown))}"
