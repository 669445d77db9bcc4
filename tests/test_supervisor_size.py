"""The controller stays readable: no class over 250 lines and no function over 40 lines in
``autoberth/control`` (measured with ``ast``, docstrings and comments included), and the
supervisor's mode machine stays near 200 lines."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

CONTROL = Path(__file__).resolve().parents[1] / "python" / "autoberth" / "control"
MAX_CLASS, MAX_FUNCTION, MAX_SUPERVISOR = 250, 40, 220


def sizes(kind) -> dict[str, int]:
    """Lines per ``kind`` node (ast.ClassDef, or functions), keyed ``module.py:Name``."""
    out = {}
    for path in sorted(CONTROL.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, kind):
                key = f"{path.name}:{node.name}"
                out[key] = max(out.get(key, 0), node.end_lineno - node.lineno + 1)
    return out


def test_the_modules_are_measured():
    names = {p.name for p in CONTROL.glob("*.py")}
    assert {"supervisor.py", "mpc.py", "rules.py", "targets.py", "situation.py", "config.py"} <= names
    assert "supervisor.py:Supervisor" in sizes(ast.ClassDef)


def test_no_class_over_250_lines():
    long = {k: n for k, n in sizes(ast.ClassDef).items() if n > MAX_CLASS}
    assert not long, f"classes over {MAX_CLASS} lines: {long}"


def test_no_function_over_40_lines():
    long = {k: n for k, n in sizes((ast.FunctionDef, ast.AsyncFunctionDef)).items() if n > MAX_FUNCTION}
    assert not long, f"functions over {MAX_FUNCTION} lines: {long}"


def test_the_mode_machine_is_about_200_lines():
    assert sizes(ast.ClassDef)["supervisor.py:Supervisor"] <= MAX_SUPERVISOR


@pytest.mark.parametrize("source, kind, limit", [
    ("class A:\n" + "    x = 1\n" * 250, ast.ClassDef, MAX_CLASS),
    ("def f():\n" + "    pass\n" * 40, ast.FunctionDef, MAX_FUNCTION),
])
def test_the_measure_catches_an_oversized_definition(source, kind, limit):
    node = next(n for n in ast.walk(ast.parse(source)) if isinstance(n, kind))
    assert node.end_lineno - node.lineno + 1 > limit


def test_the_closed_loop_uses_the_controller_interface_only():
    """``sim.run`` never reaches into ``controller.supervisor`` (nor any private attribute)."""
    sim = CONTROL.parent / "sim" / "__init__.py"
    reached = {n.attr for n in ast.walk(ast.parse(sim.read_text(encoding="utf-8")))
               if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "controller"}
    assert "step" in reached
    assert "supervisor" not in reached and not any(a.startswith("_") for a in reached), reached
