"""The parameter docs follow the nodes' ParamSpec tables: docs/parameters.md is generated from them,
and every parameter docs/nodes.md names exists (and docs/nodes.md names them all); the README
describes none by hand (it links to the generated reference)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from suspension_rig.parameter_docs import BAG_NODES, _hidden_namespaces, parameter_reference, reference_nodes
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


@pytest.mark.parametrize("doc", ["docs/nodes.md"])
@pytest.mark.parametrize("node", NODES)
def test_every_parameter_a_doc_names_exists(doc: str, node: str) -> None:
    known = set(node_specs(node, "paper"))
    documented = _documented(REPO / doc, node)
    assert documented, f"{doc} has no parameter table for {node}"
    unknown = sorted(n for n in documented if not _matches(n, known))
    assert not unknown, f"{doc} documents {node} parameters that do not exist: {unknown}"


@pytest.mark.parametrize("node", NODES)
def test_the_readme_describes_no_parameter_by_hand(node: str) -> None:
    assert not _documented(REPO / "README.md", node)
    assert "docs/parameters.md" in (REPO / "README.md").read_text()


@pytest.mark.parametrize("node", NODES)
def test_docs_nodes_md_names_every_parameter(node: str) -> None:
    documented = _documented(REPO / "docs" / "nodes.md", node)
    hidden = _hidden_namespaces(node)
    missing = sorted(n for n in node_specs(node, "paper")
                     if n.split(".", 1)[0] not in hidden and n not in documented)
    assert not missing, f"docs/nodes.md does not document {node}'s {missing}"
