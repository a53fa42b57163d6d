"""The modules' import graph: no circle anywhere, and the bring-up in layers (plan, then run).

Every import counts, lazy ones inside functions included (a circle hidden in a function is still
a circle: the modules cannot be understood, or tested, one without the other); only imports
under ``if TYPE_CHECKING:`` are left out (they never run).
"""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
PACKAGES = sorted(p.parent.name for p in SRC.glob("*/setup.py"))
RIG = SRC / "suspension_rig" / "suspension_rig"
# the plan: pure, looks at nothing outside the process
PLAN_MODULES = ("suspension_rig.run_plan", "suspension_rig.plant_facts")
# the run: claims the domain, starts, supervises, stops; given a plan, never reshapes its scenario
RUN_MODULES = ("suspension_rig.launcher", "suspension_rig.domain_claim", "suspension_rig.node_supervision",
               "suspension_rig.recorder_stop", "suspension_rig.run_result", "suspension_rig.start_checks")
# what changes a scenario: only the plan (and the callers who hand it a scenario) may call these
RESHAPING = {"with_overrides", "with_startup_counts", "with_pipeline", "with_run_id", "startup_overrides",
             "pipeline_overrides", "run_id_overrides", "view_parameters"}
LINE_LIMIT = 600


@lru_cache(maxsize=1)
def _module_files() -> dict[str, Path]:
    files = {}
    for package in PACKAGES:
        for path in sorted((SRC / package / package).rglob("*.py")):
            parts = path.relative_to(SRC / package).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            files[name] = path
    return files


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (``from pkg import module`` names the module)."""
    tree = ast.parse(path.read_text(), str(path))
    skipped = _type_checking_lines(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skipped:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name in known}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                if f"{base}.{alias.name}" in known:
                    found.add(f"{base}.{alias.name}")
                elif base in known:
                    found.add(base)
    found.discard(name)
    return found


@lru_cache(maxsize=1)
def _graph() -> dict[str, set[str]]:
    files = _module_files()
    return {name: _imports(name, path, set(files)) for name, path in files.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import circle (its modules in order, the first repeated at the end), or []."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return []

    for start in sorted(graph):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return []


def test_the_cycle_finder_finds_a_circle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_lazy_imports() -> None:
    graph = _graph()
    # graph_report imports the launcher inside run_report only
    assert "suspension_rig.launcher" in graph["suspension_rig.graph_report"]
    assert "suspension_rig.run_plan" in graph["suspension_rig.cli.graph"]


# Deferred imports that close a circle on purpose, each with its reason; nothing else may.
DEFERRED_BY_DESIGN = {
    # the compiled law step is compiled from the laws' own functions (numba_law_step imports the
    # law classes, which derive from base), and base's law_kernel setting asks for it at run time:
    # a base class reaching its subclasses' compiled form; law_kernel defers the import to the
    # first law set to "compiled", so importing base never loads numba
    ("suspension_controllers.law_kernel", "suspension_controllers.numba_law_step"),
}


def test_no_module_imports_itself_through_others() -> None:
    graph = {name: deps - {b for a, b in DEFERRED_BY_DESIGN if a == name} for name, deps in _graph().items()}
    cycle = _cycle(graph)
    assert not cycle, "import circle: " + " -> ".join(cycle)


def test_each_deferred_edge_is_deferred_and_still_needed() -> None:
    graph = _graph()
    for importer, imported in DEFERRED_BY_DESIGN:
        assert imported in graph[importer], f"{importer} no longer imports {imported}: drop the entry"
        package = importer.split(".")[0]
        tree = ast.parse((SRC / package / Path(*importer.split("."))).with_suffix(".py").read_text())
        top_level = {alias.name for node in tree.body if isinstance(node, ast.ImportFrom)
                     for alias in node.names}
        assert imported.rpartition(".")[2] not in top_level, f"{importer} imports {imported} at load time"


def test_the_plan_imports_nothing_that_runs_or_starts() -> None:
    graph = _graph()
    files = _module_files()
    for name in PLAN_MODULES:
        tree = ast.parse(files[name].read_text())
        imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                    for alias in node.names}
        imported |= {(node.module or "").split(".")[0] for node in ast.walk(tree)
                     if isinstance(node, ast.ImportFrom)}
        assert not imported & {"rclpy", "subprocess", "socket", "signal", "fcntl"}, (name, imported)
        run_side = graph[name] & set(RUN_MODULES)
        assert not run_side, f"{name} imports the run side: {run_side}"


def test_the_run_side_never_reshapes_the_scenario() -> None:
    files = _module_files()
    for name in RUN_MODULES:
        tree = ast.parse(files[name].read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and name == "suspension_rig.launcher" \
                    and node.name == "run_scenario":
                continue  # plan_run(...), then run(plan): the one place a caller's scenario enters
            for call in (n for n in ast.walk(node) if isinstance(n, ast.Call)):
                func = call.func
                called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                assert called not in RESHAPING, f"{name} line {call.lineno} calls {called}"
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in ("suspension_rig.scenario",
                                                                      "suspension_rig.run_plan"):
                names = {alias.name for alias in node.names}
                assert not names & (RESHAPING | {"resolve", "build", "load"}), (name, names)
    launcher = ast.parse(files["suspension_rig.launcher"].read_text())
    run = next(n for n in launcher.body if isinstance(n, ast.FunctionDef) and n.name == "run")
    assert [a.arg for a in run.args.args] == ["plan"], "the launcher runs a plan, not a scenario"


def test_no_bring_up_module_is_over_the_limit_without_its_reason() -> None:
    too_long = []
    for path in sorted(RIG.rglob("*.py")):
        lines = path.read_text().splitlines()
        if len(lines) > LINE_LIMIT and not any("over ~600 lines:" in line for line in lines[:3]):
            too_long.append(f"{path.relative_to(REPO)} ({len(lines)} lines)")
    assert not too_long, f"over {LINE_LIMIT} lines without a reason at the top: {too_long}"
