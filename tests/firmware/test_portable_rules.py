"""The portable firmware files keep the MicroPython rules (CPython-side static check)."""

import ast
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
FORBIDDEN_MODULES = {"numpy", "construct", "dataclasses", "typing", "enum", "abc"}


def portable_files():
    return [p for p in sorted(FIRMWARE.glob("*.py")) if p.read_text().startswith("# portable")]


def test_the_portable_set_is_what_runs_on_the_board():
    names = {p.stem for p in portable_files()}
    assert {"robot", "bldc", "dribbler", "kicker", "kinematics", "fusion", "radio_link", "telemetry_log", "hal", "config", "current_loop"} <= names
    assert not names & {"plant", "sim", "closed_loop"}


def test_portable_files_import_nothing_cpython_only():
    for path in portable_files():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [(node.module or "").split(".")[0]]
            else:
                continue
            assert not set(mods) & FORBIDDEN_MODULES, (path.name, mods)
            assert not set(mods) & {"sim.plant", "sim.robot"}, path.name


def test_portable_files_use_no_match_positional_only_or_annotations():
    for path in portable_files():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            assert not isinstance(node, ast.Match), path.name
            assert not isinstance(node, ast.AnnAssign), path.name
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                assert not node.args.posonlyargs, (path.name, node.name)
                assert node.returns is None, (path.name, node.name)
                for arg in node.args.args + node.args.kwonlyargs:
                    assert arg.annotation is None, (path.name, node.name)


def test_portable_time_comes_only_from_an_injected_clock():
    for path in portable_files():
        if path.stem == "tick_bench":
            continue  # the benchmark times itself with the interpreter's own clock
        text = path.read_text()
        assert "import time" not in text and "from time" not in text, path.name
        assert "import machine" not in text, path.name
