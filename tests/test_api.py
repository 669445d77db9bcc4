"""The public API: the README's example runs, the names are there, the package has no cycles."""
import ast
import json
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

import autoberth

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "autoberth"


def readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## From Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_docks_small(tmp_path, monkeypatch):
    code = readme_example()
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 6
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    saved = [p for p in tmp_path.rglob("metrics.json")]
    assert len(saved) == 1
    m = json.loads(saved[0].read_text())
    assert m["scenario"] == "small" and m["docked"] is True and not m["collision"]
    assert {p.name for p in saved[0].parent.iterdir()} >= {"trajectory.csv", "metrics.json", "run.png"}


def test_public_names_and_version():
    for name in autoberth.__all__:
        assert hasattr(autoberth, name), name
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert autoberth.__version__ == version
    assert "panoc" in autoberth.SOLVER_NAMES and "kinematic" in autoberth.PLANTS


def test_dock_takes_a_path_and_the_run_has_its_metrics():
    run = autoberth.dock(ROOT / "scenarios" / "small.toml")
    m = run.metrics()
    assert run.docked and run.reason == "docked" and m["docked"]
    assert run.trajectory.shape == (m["steps"] + 1, 7)
    assert m["plant"] == "kinematic" and m["solver"] == "panoc"
    path = autoberth.plan(run.scenario)
    assert path.shape[1] == 2 and list(path[0]) == list(run.scenario.start[:2])


def test_an_environment_on_the_kinematic_plant_is_refused():
    from dataclasses import replace

    from autoberth.scenario import Environment

    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    windy = replace(sc, environment=Environment(current=(0.2, 0.0), wind=(6.0, 0.5)))
    with pytest.raises(autoberth.ScenarioError, match="the kinematic plant has no wind or current"):
        autoberth.dock(windy)
    calm = replace(sc, environment=Environment())
    assert autoberth.simulate(calm).docked


def _imports(path: Path, module: str) -> set[str]:
    """autoberth modules that ``module`` imports, at any depth of its code, ``if TYPE_CHECKING:``
    blocks included: a cycle of type-only imports is still a cycle between the modules (and
    breaks as soon as one of them is needed at run time)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.split(".")
            base = base[: len(base) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            names = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            out.update(names)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mod = node.module if isinstance(node, ast.ImportFrom) else None
            for name in ([mod] if mod else [a.name for a in node.names]):
                if name.startswith("autoberth"):
                    out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    graph = {}
    for name, path in modules.items():
        deps = {d for d in _imports(path, name) if d in modules and d != name}
        graph[name] = deps
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (a list of modules, first = last), or None."""
    colour: dict[str, int] = {}
    path: list[str] = []

    def visit(u: str) -> list[str] | None:
        colour[u] = 1
        path.append(u)
        for v in sorted(graph.get(u, ())):
            if colour.get(v) == 1:
                return path[path.index(v):] + [v]
            if v not in colour and (cycle := visit(v)):
                return cycle
        colour[u] = 2
        path.pop()
        return None

    for u in sorted(graph):
        if u not in colour and (cycle := visit(u)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_type_only_imports_count(tmp_path):
    path = tmp_path / "mod.py"
    path.write_text("from typing import TYPE_CHECKING\n"
                    "if TYPE_CHECKING:\n    from .scenario import Harbor\n    import autoberth.sim\n")
    assert _imports(path, "autoberth.geometry") == {"autoberth.scenario", "autoberth.sim"}


def test_the_package_has_no_import_cycle():
    graph = import_graph()
    # the package's face (__init__) imports the API; every module reaches it only as the parent
    graph.pop("autoberth")
    assert len(graph) >= 20
    assert find_cycle(graph) is None, find_cycle(graph)
    assert "autoberth.outputs.metrics" not in graph["autoberth.sim"]  # the loop imports no metrics


@pytest.mark.parametrize("module", ["mpc", "supervisor", "problem"])
def test_the_controller_functions_fit_on_a_screen(module):
    tree = ast.parse((PACKAGE / "control" / f"{module}.py").read_text(encoding="utf-8"))
    long = {n.name: n.end_lineno - n.lineno + 1 for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef) and n.end_lineno - n.lineno + 1 > 40}
    assert not long, long


def test_controller_step_is_supervisor_builder_solve():
    src = ast.get_source_segment((PACKAGE / "control" / "mpc.py").read_text(encoding="utf-8"), next(
        n for n in ast.walk(ast.parse((PACKAGE / "control" / "mpc.py").read_text(encoding="utf-8")))
        if isinstance(n, ast.FunctionDef) and n.name == "step"))
    order = [src.index(call) for call in ("_replan_if_asked(", "supervisor.targets(",
                                          "build_parameters(", "keeper.solve(")]
    assert order == sorted(order)


def test_run_metrics_count_time_in_each_mode():
    sc = autoberth.load_scenario(ROOT / "scenarios" / "reverse-berth.toml")
    m = autoberth.dock(replace(sc, goal=replace(sc.goal, approach="stern"))).metrics()
    assert set(m["time_in_mode_s"]) == {"transit", "staging", "astern"}
    assert sum(m["time_in_mode_s"].values()) == pytest.approx(m["steps"] * 0.25)
