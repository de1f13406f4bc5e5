"""Our source files as parsed trees, and every import in them resolved to a dotted module name.

The one reader of imports for the layer test (tests/test_layers.py) and the image builder
(tools/images.py): files are parsed, never imported, so a module that would fail to import under
one interpreter is still read. It does not judge anything; the callers hold the rules.
"""

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOPS = ("protocol", "drivers", "firmware", "basestation", "host_ai", "view", "sim_radio", "sim", "tests", "benchmarks", "tools")
MARKER = "# portable"
# What MicroPython itself provides (docs.micropython.org/en/latest/library/, "Python standard
# libraries and micro-libraries" and "MicroPython-specific libraries"), as far as our code may use it.
MICROPYTHON_BUILTINS = frozenset({
    "array", "asyncio", "binascii", "builtins", "cmath", "collections", "errno", "gc", "gzip",
    "hashlib", "heapq", "io", "json", "math", "os", "platform", "random", "re", "select", "socket",
    "ssl", "struct", "sys", "time", "zlib", "_thread", "machine", "micropython", "uctypes", "framebuf",
})


@dataclass(frozen=True)
class Source:
    """One parsed file: `module` is its dotted name, `path` relative to the tree's root."""

    module: str
    path: Path
    tree: ast.Module
    portable: bool

    @property
    def package(self) -> str:
        """The package a relative import in this module starts from."""
        return self.module if self.path.name == "__init__.py" else self.module.rpartition(".")[0]


@dataclass(frozen=True)
class Import:
    """One import statement's target, resolved to a dotted name (ours or not)."""

    source: Source
    target: str
    names: tuple[str, ...]  # the names of `from target import ...`; () for `import target`
    line: int
    cpython_only: bool  # under `if sys.implementation.name != "micropython":`
    type_only: bool  # under `if TYPE_CHECKING:`: never executed

    @property
    def where(self) -> str:
        return f"{self.source.path}:{self.line}"


def module_name(path: Path) -> str:
    """The dotted name a file has relative to its tree's root: a/b/c.py -> a.b.c, a/b/__init__.py -> a.b."""
    parts = list(path.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def read_source(path: Path, module: str, shown: Path) -> Source:
    """Parse one file as `module`; `shown` is the path messages name it by."""
    text = path.read_text(encoding="utf-8")
    return Source(module, shown, ast.parse(text, str(shown)), text.startswith(MARKER))


def load_sources(root: Path = ROOT, tops: tuple[str, ...] = TOPS) -> dict[str, Source]:
    """Every .py under the top-level directories `tops` of `root`, by dotted module name.

    A `manifest.py` is a build description (tools/images.py evaluates it), not a module: left out.
    """
    sources = {}
    for directory in tops:
        for path in sorted((root / directory).rglob("*.py")):
            rel = path.relative_to(root)
            if "__pycache__" in rel.parts or rel.name == "manifest.py":
                continue
            module = module_name(rel)
            sources[module] = read_source(path, module, rel)
    return sources


def _is_cpython_guard(test: ast.expr) -> bool | None:
    """True for `sys.implementation.name != "micropython"`, False for `==`, else None."""
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1):
        return None
    sides = [ast.unparse(test.left), ast.unparse(test.comparators[0])]
    if "sys.implementation.name" not in sides or "'micropython'" not in sides:
        return None
    if isinstance(test.ops[0], ast.NotEq):
        return True
    return False if isinstance(test.ops[0], ast.Eq) else None


def imports(source: Source, sources: dict[str, Source]) -> list[Import]:
    """Every import in `source`, at any depth, resolved: `from a import b` names the module a.b
    when there is one, else a."""
    found = []

    def visit(node: ast.AST, cpython_only: bool, type_only: bool) -> None:
        if isinstance(node, ast.If):
            guard = _is_cpython_guard(node.test)
            typing_block = ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
            for child in node.body:
                visit(child, cpython_only or guard is True, type_only or typing_block)
            for child in node.orelse:
                visit(child, cpython_only or guard is False, type_only)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append(Import(source, alias.name, (), node.lineno, cpython_only, type_only))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = source.package.split(".")
                package = package[: len(package) - (node.level - 1)]
                base = ".".join([*package, base] if base else package)
            names = tuple(alias.name for alias in node.names)
            submodules = [f"{base}.{name}" for name in names if f"{base}.{name}" in sources]
            for target in submodules or [base]:
                found.append(Import(source, target, names, node.lineno, cpython_only, type_only))
        for child in ast.iter_child_nodes(node):
            visit(child, cpython_only, type_only)

    visit(source.tree, False, False)
    return found




def top(module: str) -> str:
    return module.split(".")[0]


def parents(module: str) -> list[str]:
    """The packages that importing `module` runs first, outermost first."""
    parts = module.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]
