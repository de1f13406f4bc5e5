"""Build the device images from their manifests and check that each one stands on its own.

`python -m tools.images [robot] [board]` (`make images`) compiles every module a manifest lists
with mpy-cross into build/<image>/, package paths kept (firmware/robot.py -> firmware/robot.mpy),
then checks the image: no listed module imports anything but the image's own modules and
MicroPython's built-ins; the image holds every module its entry points import, transitively; and
every module imports under the real `micropython` (unix port, a microcontroller-sized heap) with
nothing but the image on its path. tests/tools/test_images.py runs the same checks in `make test`.

A manifest is a micropython-lib style `manifest.py`, evaluated with `module`, `package` and
`include` as MicroPython's tools/manifestfile.py defines them (paths relative to the manifest
being read, an included directory means its manifest.py). Nothing else is defined: `require`,
`freeze` and friends raise ManifestError. It does not flash a device or freeze modules into a
firmware build.
"""

import argparse
import ast
import collections
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tools.sources import (
    MICROPYTHON_BUILTINS,
    ROOT,
    Source,
    imports,
    load_sources,
    module_name,
    parents,
    read_source,
    top,
)

BUILD = ROOT / "build"
MPY_CROSS = Path(sys.executable).parent / "mpy-cross"  # the virtual environment's, as the Makefile's
MICROPYTHON = Path(sys.executable).parent / "micropython"
HEAP = "256K"  # a microcontroller-sized heap (an STM32F7 has 256 to 512 KiB of RAM in all)


@dataclass(frozen=True)
class Image:
    """A device's image: its manifest and the modules the device starts from."""

    name: str
    manifest: Path
    entry_points: tuple[str, ...]


IMAGES = {
    "robot": Image("robot", ROOT / "firmware" / "manifest.py", ("firmware.robot",)),
    "board": Image(
        "board",
        ROOT / "basestation" / "board" / "manifest.py",
        ("basestation.board.scheduler", "basestation.board.pc_link"),
    ),
}


class ManifestError(ValueError):
    """A manifest that cannot be read: a bad call, a missing file, two files for one target."""


class ImageError(RuntimeError):
    """An image that does not build or does not stand on its own; the message lists every fault."""

    def __init__(self, image: str, faults: list[str]) -> None:
        super().__init__(f"{image}: " + "\n  ".join(["", *faults]).lstrip())
        self.faults = faults


@dataclass(frozen=True)
class Entry:
    """One file of an image: where it comes from and its path inside the image."""

    source: Path
    target: str  # posix path inside the image, e.g. "firmware/robot.py"
    opt: int | None = None  # mpy-cross optimisation level, as in manifestfile.py

    @property
    def module(self) -> str:
        return module_name(Path(self.target))


@dataclass
class _ManifestReader:
    entries: dict[str, Entry] = field(default_factory=dict)
    visited: set[Path] = field(default_factory=set)
    directory: list[Path] = field(default_factory=list)

    def include(self, manifest_path: str) -> None:
        path = self._resolve(manifest_path)
        if path.is_dir():
            path = path / "manifest.py"
        if path in self.visited:
            return
        self.visited.add(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ManifestError(f"cannot read manifest {path}: {exc.strerror}") from None
        self.directory.append(path.parent)
        functions = {"module": self.module, "package": self.package, "include": self.include}
        try:
            exec(compile(text, str(path), "exec"), {"__file__": str(path), **functions})
        except ManifestError:
            raise
        except Exception as exc:
            raise ManifestError(f"{path}: {type(exc).__name__}: {exc}") from exc
        finally:
            self.directory.pop()

    def module(self, module_path: str, base_path: str = ".", opt: int | None = None) -> None:
        if not module_path.endswith(".py"):
            raise ManifestError(f"module must be a .py file: {module_path!r}")
        self._add(self._resolve(base_path) / module_path, module_path, opt)

    def package(
        self, package_path: str, files: list[str] | None = None, base_path: str = ".", opt: int | None = None
    ) -> None:
        base = self._resolve(base_path)
        if files is None:
            found = sorted((base / package_path).rglob("*.py"))
            files = [p.relative_to(base / package_path).as_posix() for p in found if "__pycache__" not in p.parts]
        for name in files:
            self._add(base / package_path / name, f"{package_path}/{name}", opt)

    def _resolve(self, path: str) -> Path:
        here = self.directory[-1] if self.directory else Path.cwd()
        return (here / path).resolve()

    def _add(self, source: Path, target: str, opt: int | None) -> None:
        target = Path(target).as_posix()
        if target.startswith("../") or target.startswith("/") or not target.endswith(".py"):
            raise ManifestError(f"target {target!r} must be a .py path inside the image")
        if not source.is_file():
            raise ManifestError(f"no such file: {source}")
        known = self.entries.get(target)
        if known is not None and known.source != source:
            raise ManifestError(f"{target} is listed from {known.source} and from {source}")
        self.entries[target] = Entry(source, target, opt)


def read_manifest(path: Path) -> list[Entry]:
    """The files a manifest (and what it includes) lists, in the order listed."""
    reader = _ManifestReader()
    reader.include(str(path.resolve()))
    return list(reader.entries.values())


def compile_image(entries: list[Entry], out_dir: Path, mpy_cross: Path) -> list[Path]:
    """Compile every entry into out_dir (emptied first); raises ImageError naming each failure."""
    shutil.rmtree(out_dir, ignore_errors=True)
    written, faults = [], []
    for entry in entries:
        out = out_dir / Path(entry.target).with_suffix(".mpy")
        out.parent.mkdir(parents=True, exist_ok=True)
        command = [str(mpy_cross), "-o", str(out), "-s", entry.target]
        if entry.opt is not None:
            command.append(f"-O{entry.opt}")
        result = subprocess.run([*command, str(entry.source)], capture_output=True, text=True)
        if result.returncode != 0:
            faults.append(f"{entry.target} does not compile: {result.stderr.strip()}")
        else:
            written.append(out)
    if faults:
        raise ImageError(out_dir.name, faults)
    return written


def _shown(path: Path) -> Path:
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def _image_sources(entries: list[Entry]) -> dict[str, Source]:
    return {entry.module: read_source(entry.source, entry.module, _shown(entry.source)) for entry in entries}


def outside_imports(entries: list[Entry], tree: dict[str, Source] | None = None) -> list[str]:
    """Imports of an image's modules that are neither the image's own nor MicroPython's built-ins
    (CPython-only branches under `if sys.implementation.name != "micropython":` excepted)."""
    image = _image_sources(entries)
    known = {**(load_sources() if tree is None else tree), **image}
    found = []
    for source in image.values():
        for imp in imports(source, known):
            if imp.cpython_only or imp.type_only:
                continue
            if imp.target not in known and top(imp.target) in MICROPYTHON_BUILTINS:
                continue
            missing = [module for module in [*parents(imp.target), imp.target] if module not in image]
            if missing:
                found.append(
                    f"{imp.where}: imports {missing[0]}, neither in the image nor a MicroPython built-in"
                )
    return found


def missing_modules(
    entries: list[Entry], entry_points: tuple[str, ...], tree: dict[str, Source] | None = None
) -> list[str]:
    """Our modules the entry points import, transitively, that the manifest does not list."""
    image = _image_sources(entries)
    known = {**(load_sources() if tree is None else tree), **image}
    ours = {top(module) for module in known}
    needed_by: dict[str, str] = {}
    todo = collections.deque((module, "an entry point") for module in entry_points)
    while todo:  # breadth first: "needed by" names the shortest way in
        module, by = todo.popleft()
        if module in needed_by:
            continue
        needed_by[module] = by
        todo.extend((parent, module) for parent in parents(module))
        if module in known:
            for imp in imports(known[module], known):
                if not (imp.cpython_only or imp.type_only) and top(imp.target) in ours:
                    todo.append((imp.target, module))
    return [
        f"{module} (needed by {by}) is not in the manifest"
        for module, by in sorted(needed_by.items())
        if module not in image
    ]


# Runs under MicroPython: import each module with only the image on the path, then report the heap.
_IMPORT_ALL = """
import gc, sys
sys.path[:] = [{path!r}]
gc.collect()
before = gc.mem_alloc()
failed = 0
for name in {modules!r}:
    try:
        __import__(name)
    except Exception as exc:
        failed += 1
        print("FAIL", name)
        sys.print_exception(exc)
gc.collect()
print("heap_bytes", gc.mem_alloc() - before)
sys.exit(1 if failed else 0)
"""


def import_under_micropython(image_dir: Path, modules: list[str], micropython: Path, heap: str = HEAP) -> int:
    """Import every module under `micropython -X heapsize=heap` with only image_dir on sys.path;
    returns the heap the imported modules hold (bytes), or raises ImageError with each failure."""
    script = _IMPORT_ALL.format(path=str(image_dir), modules=modules)
    ast.parse(script)  # a typo here would otherwise look like a failing image
    result = subprocess.run(
        [str(micropython.absolute()), "-X", f"heapsize={heap}", "-c", script],
        capture_output=True,
        text=True,
        cwd=image_dir,
        timeout=60,
    )
    lines = result.stdout.splitlines()
    if result.returncode != 0 or not lines or not lines[-1].startswith("heap_bytes "):
        detail = (result.stdout + result.stderr).strip() or f"exit status {result.returncode}"
        raise ImageError(image_dir.name, [f"under micropython -X heapsize={heap}:\n{detail}"])
    return int(lines[-1].split()[1])


@dataclass(frozen=True)
class Built:
    image: str
    out_dir: Path
    modules: int
    mpy_bytes: int
    heap_bytes: int

    def line(self) -> str:
        return (
            f"{self.image}: {self.modules} modules, {self.mpy_bytes / 1024:.1f} KiB of .mpy in "
            f"{_shown(self.out_dir)}/; all import under micropython -X heapsize={HEAP} "
            f"(the imported modules hold {self.heap_bytes / 1024:.1f} KiB of heap)"
        )


def build(
    image: Image, out_root: Path, mpy_cross: Path, micropython: Path, tree: dict[str, Source] | None = None
) -> Built:
    """Read, check, compile and import one image; raises ManifestError or ImageError."""
    entries = read_manifest(image.manifest)
    tree = load_sources() if tree is None else tree
    faults = outside_imports(entries, tree) + missing_modules(entries, image.entry_points, tree)
    if faults:
        raise ImageError(image.name, faults)
    out_dir = out_root / image.name
    written = compile_image(entries, out_dir, mpy_cross)
    heap = import_under_micropython(out_dir, [entry.module for entry in entries], micropython)
    return Built(image.name, out_dir, len(written), sum(p.stat().st_size for p in written), heap)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.images", description=__doc__.splitlines()[0])
    parser.add_argument("images", nargs="*", metavar="IMAGE", help=f"any of {', '.join(IMAGES)} (default: all)")
    parser.add_argument("--out", type=Path, default=BUILD, help="default: build/")
    parser.add_argument("--mpy-cross", type=Path, default=MPY_CROSS)
    parser.add_argument("--micropython", type=Path, default=MICROPYTHON)
    args = parser.parse_args(argv)
    unknown = [name for name in args.images if name not in IMAGES]
    if unknown:
        parser.error(f"unknown image {', '.join(unknown)} (have: {', '.join(IMAGES)})")
    failed = 0
    tree = load_sources()
    for name in args.images or IMAGES:
        try:
            print(build(IMAGES[name], args.out, args.mpy_cross, args.micropython, tree).line())
        except (ManifestError, ImageError) as exc:
            failed += 1
            print(f"images: {exc}", file=sys.stderr)
        except FileNotFoundError as exc:
            print(f"images: no {exc.filename} (`make install` provides it)", file=sys.stderr)
            return 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
