"""The layers of the stack and the MicroPython rules, checked statically over every source file.

Every `.py` under the repository's packages is parsed (never imported) and each import is
resolved to one of our modules, wherever it stands (function bodies included). The rules:

- production (protocol, firmware, basestation, host_ai) never imports the simulation (sim,
  sim_radio);
- a module imports only from its own layer or the layers below it
  (host_ai > basestation > {basestation.board, firmware} > protocol; sim > sim_radio > production;
  tools/ are for the tests and themselves);
- no package imports the test suite or the benchmarks (tests and benchmarks import each other's
  code neither);
- no circle of imports among our modules;
- every portable file (first line `# portable`) keeps the MicroPython rules, wherever it lives.

Each rule is a function from a set of sources to a list of violations (one readable line each), so
the same functions run on the real tree and on a scratch tree built to break them. It does not
check what a module does at run time: tests/tools/test_images.py runs the device images under MicroPython.
"""

import ast

import pytest

from tools.sources import MICROPYTHON_BUILTINS, TOPS, Source, imports, load_sources, parents, top

PRODUCTION = ("protocol", "drivers", "firmware", "basestation", "host_ai", "view")
SIMULATION = ("sim", "sim_radio")
# Layer -> the layers it may import from (its own included). The most specific prefix names a
# module's layer, so basestation.board is a layer of its own below the PC side of basestation.
LAYERS = {
    "protocol": {"protocol"},
    "drivers": {"drivers", "protocol"},
    "firmware": {"firmware", "protocol"},
    "basestation.board": {"basestation.board", "protocol"},
    "view": {"view"},  # the live view imports nothing of ours: every tool above may use it
    "basestation": {"basestation", "basestation.board", "firmware", "protocol", "view"},
    "host_ai": {"host_ai", "basestation", "basestation.board", "firmware", "protocol", "view"},
    "sim_radio": {"sim_radio", *PRODUCTION, "basestation.board"},
    "sim": {"sim", "sim_radio", *PRODUCTION, "basestation.board"},
}
NOBODY_IMPORTS = ("tests", "benchmarks")

FORBIDDEN_IN_PORTABLE = {"numpy", "construct", "dataclasses", "typing", "enum", "abc"}
# Clocks come in through an injected object; only these modules read `time` themselves.
TIME_ALLOWED = {
    "protocol.compat": {"ticks_add", "ticks_diff"},  # the tick arithmetic shim, no clock
    "sim.tick_bench": None,  # the benchmark body times itself with the interpreter's clock
}
# Only the shim imports `micropython` (for `const`); everything else takes `const` from it.
MICROPYTHON_MODULE_ALLOWED = {"protocol.compat"}


def layer_of(module: str) -> str | None:
    """The most specific layer whose prefix names `module`, or None outside the layers."""
    best = None
    for layer in LAYERS:
        if (module == layer or module.startswith(layer + ".")) and (best is None or len(layer) > len(best)):
            best = layer
    return best


def _ours(target: str) -> bool:
    return top(target) in TOPS


def simulation_import_violations(sources: dict[str, Source]) -> list[str]:
    """Production modules that import sim or sim_radio."""
    return [
        f"{imp.where}: production module {imp.source.module} imports the simulation ({imp.target})"
        for source in sources.values()
        if top(source.module) in PRODUCTION
        for imp in imports(source, sources)
        if top(imp.target) in SIMULATION
    ]


def layer_violations(sources: dict[str, Source]) -> list[str]:
    """Imports upwards or sideways in the layer order (the simulation and the test suite have
    rules of their own)."""
    found = []
    for source in sources.values():
        layer = layer_of(source.module)
        if layer is None:
            continue
        for imp in imports(source, sources):
            target_layer = layer_of(imp.target)
            if target_layer in LAYERS[layer] or not _ours(imp.target) or top(imp.target) in NOBODY_IMPORTS:
                continue  # allowed, not ours, or suite_import_violations says it
            if top(source.module) in PRODUCTION and top(imp.target) in SIMULATION:
                continue  # simulation_import_violations says it
            found.append(
                f"{imp.where}: {source.module} (layer {layer}) imports {imp.target} "
                f"({'layer ' + target_layer if target_layer else 'outside the layers'})"
            )
    return found


def suite_import_violations(sources: dict[str, Source]) -> list[str]:
    """Imports of tests or benchmarks from anywhere outside them (and between the two)."""
    return [
        f"{imp.where}: {source.module} imports {imp.target}"
        for source in sources.values()
        for imp in imports(source, sources)
        if top(imp.target) in NOBODY_IMPORTS and top(imp.target) != top(source.module)
    ]


def cycle_violations(sources: dict[str, Source]) -> list[str]:
    """Each circle of imports among our modules (a strongly connected component), once.

    Imports under `if TYPE_CHECKING:` never run and are left out: they are how two modules that
    name each other's types (the simulator and its radios) keep their run-time imports acyclic.
    The layer rules still count them.
    """
    graph = {
        module: sorted(
            {imp.target for imp in imports(source, sources) if imp.target in sources and not imp.type_only}
            - {module}
        )
        for module, source in sources.items()
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def connect(module: str) -> None:  # Tarjan's algorithm, iteratively over each node's edges
        work = [(module, iter(graph[module]))]
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        while work:
            node, edges = work[-1]
            for target in edges:
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    on_stack.add(target)
                    work.append((target, iter(graph[target])))
                    break
                if target in on_stack:
                    low[node] = min(low[node], index[target])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        cycles.append("import cycle: " + " <-> ".join(sorted(component)))

    for module in sorted(graph):
        if module not in index:
            connect(module)
    return cycles


def _is_trivially_portable(source: Source) -> bool:
    """A package __init__ holding nothing but a docstring runs anywhere."""
    body = source.tree.body
    return source.path.name == "__init__.py" and all(
        isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) for node in body
    )


def portable_violations(sources: dict[str, Source]) -> list[str]:
    """The MicroPython rules, for every portable file wherever it lives."""
    found = []
    for source in sources.values():
        if not source.portable:
            continue
        where = source.path
        for node in ast.walk(source.tree):
            line = getattr(node, "lineno", 0)
            if isinstance(node, ast.Match):
                found.append(f"{where}:{line}: match statement in a portable file")
            elif isinstance(node, ast.AnnAssign):
                found.append(f"{where}:{line}: annotated assignment in a portable file")
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                name = getattr(node, "name", "lambda")
                args = node.args
                if args.posonlyargs:
                    found.append(f"{where}:{line}: positional-only parameters in {name}")
                every = args.posonlyargs + args.args + args.kwonlyargs + [args.vararg, args.kwarg]
                if getattr(node, "returns", None) is not None or any(a is not None and a.annotation is not None for a in every):
                    found.append(f"{where}:{line}: annotations in {name}")
        for imp in imports(source, sources):
            if imp.cpython_only:
                continue
            name = top(imp.target)
            if name in FORBIDDEN_IN_PORTABLE:
                found.append(f"{imp.where}: portable file imports {imp.target} (CPython only)")
            elif name == "machine":
                found.append(f"{imp.where}: portable file imports machine (hardware comes in through constructors)")
            elif name == "time" and source.module in TIME_ALLOWED:
                allowed = TIME_ALLOWED[source.module]
                if allowed is not None and not (imp.names and set(imp.names) <= allowed):
                    found.append(f"{imp.where}: {source.module} may take only {sorted(allowed)} from time")
            elif name == "time":
                found.append(f"{imp.where}: portable file imports time (clocks are injected)")
            elif name == "micropython" and source.module not in MICROPYTHON_MODULE_ALLOWED:
                found.append(f"{imp.where}: portable file imports micropython (take const from protocol.compat)")
            elif _ours(imp.target):
                for module in [*parents(imp.target), imp.target]:
                    target = sources.get(module)
                    if target is None:
                        if module == imp.target:
                            found.append(f"{imp.where}: portable file imports {module}, which is not in the tree")
                    elif not (target.portable or _is_trivially_portable(target)):
                        found.append(f"{imp.where}: portable file imports {module}, which is not portable")
            elif name not in MICROPYTHON_BUILTINS:
                found.append(f"{imp.where}: portable file imports {imp.target}, which MicroPython lacks")
    return found


CHECKS = (
    simulation_import_violations,
    layer_violations,
    suite_import_violations,
    cycle_violations,
    portable_violations,
)


@pytest.fixture(scope="module")
def tree() -> dict[str, Source]:
    return load_sources()


def _none(found: list[str]) -> None:
    assert not found, "\n".join(["", *found])


def test_production_never_imports_the_simulation(tree):
    _none(simulation_import_violations(tree))


def test_each_module_imports_only_its_own_layer_or_below(tree):
    _none(layer_violations(tree))


def test_no_package_imports_the_tests_or_the_benchmarks(tree):
    _none(suite_import_violations(tree))


def test_our_modules_import_in_no_circle(tree):
    _none(cycle_violations(tree))


def test_every_portable_file_keeps_the_micropython_rules(tree):
    _none(portable_violations(tree))


def test_the_device_code_is_portable_and_the_simulated_hardware_is_not_in_firmware(tree):
    portable = {module for module, source in tree.items() if source.portable}
    firmware = {module for module in tree if top(module) == "firmware" and module != "firmware"}
    assert firmware <= portable, firmware - portable
    assert {"basestation.board.scheduler", "basestation.board.pc_link"} <= portable
    assert {"protocol.compat", "protocol.portable", "protocol.link", "protocol.radio"} <= portable
    assert not {m for m in firmware if m.rpartition(".")[2] in {"plant", "sim", "closed_loop"}}


def test_the_rules_see_imports_inside_functions_and_relative_ones(tree):
    source = tree["tests.host_ai.planning.test_errt"]
    assert "tests.host_ai.planning.exact" in {imp.target for imp in imports(source, tree)}
    cli = tree["host_ai.cli"]
    assert any(imp.target.startswith("host_ai.") for imp in imports(cli, tree))


# ----- the checks can fail: a scratch tree that breaks each rule once -----

SCRATCH_BASE = {
    "protocol/__init__.py": '"""Frames."""\n',
    "protocol/compat.py": "# portable\ntry:\n    from micropython import const\nexcept ImportError:\n    pass\n",
    "firmware/__init__.py": "",
    "sim/__init__.py": "",
    "sim/plant.py": "PLANT = 1\n",
    "basestation/__init__.py": "",
    "basestation/board/__init__.py": "",
    "host_ai/__init__.py": "",
    "tests/__init__.py": "",
    "tests/helpers.py": "HELP = 1\n",
    "benchmarks/__init__.py": "",
}
BREAKS = {
    "a production module importing sim inside a function": (
        {"firmware/robot.py": "# portable\ndef build():\n    from sim.plant import PLANT\n    return PLANT\n"},
        simulation_import_violations,
        "firmware/robot.py:3: production module firmware.robot imports the simulation (sim.plant)",
    ),
    "the board importing the PC side": (
        {"basestation/link.py": "X = 1\n", "basestation/board/scheduler.py": "# portable\nfrom basestation.link import X\n"},
        layer_violations,
        "basestation/board/scheduler.py:2: basestation.board.scheduler (layer basestation.board) imports basestation.link (layer basestation)",
    ),
    "protocol importing firmware": (
        {"firmware/config.py": "# portable\n", "protocol/frames.py": "import firmware.config\n"},
        layer_violations,
        "protocol/frames.py:1: protocol.frames (layer protocol) imports firmware.config (layer firmware)",
    ),
    "basestation importing host_ai": (
        {"host_ai/field.py": "F = 1\n", "basestation/cli.py": "from host_ai import field\n"},
        layer_violations,
        "basestation/cli.py:1: basestation.cli (layer basestation) imports host_ai.field (layer host_ai)",
    ),
    "firmware importing a developer tool": (
        {"tools/__init__.py": "", "tools/sources.py": "", "firmware/bldc.py": "import tools.sources\n"},
        layer_violations,
        "firmware/bldc.py:1: firmware.bldc (layer firmware) imports tools.sources (outside the layers)",
    ),
    "a benchmark importing a test helper": (
        {"benchmarks/bench_x.py": "from tests.helpers import HELP\n"},
        suite_import_violations,
        "benchmarks/bench_x.py:1: benchmarks.bench_x imports tests.helpers",
    ),
    "two modules importing each other": (
        {
            "host_ai/a.py": "import host_ai.b\n",
            "host_ai/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import host_ai.c\n"
            "def f():\n    import host_ai.a\n",
            "host_ai/c.py": "import host_ai.b\n",
        },
        cycle_violations,
        "import cycle: host_ai.a <-> host_ai.b",
    ),
    "a portable file with annotations": (
        {"firmware/kicker.py": "# portable\ndef fire(strength: float):\n    return strength\n"},
        portable_violations,
        "firmware/kicker.py:2: annotations in fire",
    ),
    "a portable test with positional-only parameters": (
        {"tests/test_x.py": "# portable\ndef helper(a, /):\n    return a\n"},
        portable_violations,
        "tests/test_x.py:2: positional-only parameters in helper",
    ),
    "a portable file with a match statement": (
        {"sim/hal.py": "# portable\ndef f(x):\n    match x:\n        case 1:\n            return 2\n"},
        portable_violations,
        "sim/hal.py:3: match statement in a portable file",
    ),
    "a portable file importing dataclasses": (
        {"protocol/messages.py": "# portable\nfrom dataclasses import dataclass\n"},
        portable_violations,
        "protocol/messages.py:2: portable file imports dataclasses (CPython only)",
    ),
    "a portable file reading the clock": (
        {"firmware/fusion.py": "# portable\ndef now():\n    import time\n    return time.ticks_us()\n"},
        portable_violations,
        "firmware/fusion.py:3: portable file imports time (clocks are injected)",
    ),
    "a portable file importing machine": (
        {"firmware/hal.py": "# portable\nfrom machine import Pin\n"},
        portable_violations,
        "firmware/hal.py:2: portable file imports machine (hardware comes in through constructors)",
    ),
    "a portable file importing a CPython module of ours": (
        {"protocol/codec.py": "import construct\n", "protocol/link.py": "# portable\nfrom protocol.codec import x\n"},
        portable_violations,
        "protocol/link.py:2: portable file imports protocol.codec, which is not portable",
    ),
    "a portable file under a package whose __init__ is CPython only": (
        {"basestation/__init__.py": "import serial\n", "basestation/board/pc_link.py": "# portable\nimport basestation.board\n"},
        portable_violations,
        "basestation/board/pc_link.py:2: portable file imports basestation, which is not portable",
    ),
}


@pytest.mark.parametrize("case", sorted(BREAKS))
def test_each_rule_reports_a_violation_in_a_scratch_tree(tmp_path, case):
    files, check, expected = BREAKS[case]
    for rel, text in {**SCRATCH_BASE, **files}.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    sources = load_sources(tmp_path)
    found = check(sources)
    assert expected in found, found


def test_the_scratch_base_itself_breaks_no_rule(tmp_path):
    for rel, text in SCRATCH_BASE.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    sources = load_sources(tmp_path)
    assert [line for rule in CHECKS for line in rule(sources)] == []
