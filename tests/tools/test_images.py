"""The device images: their manifests read as micropython-lib's are, and each image stands alone.

The checks `make images` runs, here inside `make test`: every manifest module compiles with
mpy-cross, imports under the real micropython with only the image on its path, imports nothing
outside the image, and the image holds everything its entry points import. Scratch manifests and
images show that each check fails when it should.
"""

import pytest

from tools.images import (
    HEAP,
    IMAGES,
    MICROPYTHON,
    MPY_CROSS,
    Entry,
    ImageError,
    ManifestError,
    compile_image,
    import_under_micropython,
    missing_modules,
    outside_imports,
    read_manifest,
)
from tools.sources import load_sources, top

HEAP_BYTES = int(HEAP.rstrip("K")) * 1024


@pytest.fixture(scope="module")
def tree():
    return load_sources()


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """Each image's manifest entries and the directory they were compiled into."""
    out = tmp_path_factory.mktemp("images")
    built = {}
    for name, image in IMAGES.items():
        entries = read_manifest(image.manifest)
        written = compile_image(entries, out / name, MPY_CROSS)
        built[name] = (entries, out / name, written)
    return built


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_every_manifest_module_compiles_keeping_its_package_path(compiled, name):
    entries, out_dir, written = compiled[name]
    assert sorted(p.relative_to(out_dir).as_posix() for p in written) == sorted(
        e.target[: -len(".py")] + ".mpy" for e in entries
    )


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_every_manifest_module_imports_under_micropython_with_only_the_image(compiled, name):
    entries, out_dir, _ = compiled[name]
    heap = import_under_micropython(out_dir, [e.module for e in entries], MICROPYTHON)
    assert 0 < heap < HEAP_BYTES


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_no_manifest_module_imports_outside_its_image(tree, name):
    assert outside_imports(read_manifest(IMAGES[name].manifest), tree) == []


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_each_image_holds_everything_its_entry_points_import(tree, name):
    image = IMAGES[name]
    entries = read_manifest(image.manifest)
    assert set(image.entry_points) <= {e.module for e in entries}
    assert missing_modules(entries, image.entry_points, tree) == []


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_an_image_holds_no_tests_no_simulation_and_no_cpython_code(tree, name):
    modules = {e.module for e in read_manifest(IMAGES[name].manifest)}
    assert not {m for m in modules if top(m) in {"tests", "benchmarks", "sim", "sim_radio", "host_ai"}}
    assert all(tree[m].portable or tree[m].path.name == "__init__.py" for m in modules)


def test_the_board_image_holds_no_pc_side_and_the_robot_image_no_board(tree):
    board = {e.module for e in read_manifest(IMAGES["board"].manifest)}
    robot = {e.module for e in read_manifest(IMAGES["robot"].manifest)}
    assert board & {"basestation.link", "basestation.cli", "basestation.stats", "protocol.codec"} == set()
    assert not {m for m in robot if m.startswith("basestation")}
    assert "protocol.golden" not in board | robot  # test vectors stay off the devices


# ----- the manifest reader, as micropython-lib's manifestfile.py -----


def _write(root, files):
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_manifest_paths_are_relative_to_the_manifest_being_read(tmp_path):
    _write(tmp_path, {
        "src/pkg/__init__.py": "",
        "src/pkg/a.py": "",
        "src/pkg/sub/b.py": "",
        "src/single.py": "",
        "lib/manifest.py": 'package("pkg", files=["__init__.py", "a.py"], base_path="../src")\n',
        "app/manifest.py": 'include("../lib")\ninclude("../lib/manifest.py")\n'
        'package("pkg", base_path="../src")\nmodule("single.py", base_path="../src", opt=2)\n',
    })
    entries = read_manifest(tmp_path / "app" / "manifest.py")
    assert [e.target for e in entries] == ["pkg/__init__.py", "pkg/a.py", "pkg/sub/b.py", "single.py"]
    assert [e.module for e in entries] == ["pkg", "pkg.a", "pkg.sub.b", "single"]
    assert entries[1].source == tmp_path / "src" / "pkg" / "a.py"
    assert entries[-1].opt == 2


@pytest.mark.parametrize(
    ("manifest", "message"),
    [
        ('require("aioble")\n', "NameError"),
        ('module("missing.py")\n', "no such file"),
        ('module("notes.txt")\n', "must be a .py file"),
        ('include("nowhere.py")\n', "cannot read manifest"),
        ('module("x.py")\nmodule("x.py", base_path="other")\n', "is listed from"),
    ],
)
def test_a_bad_manifest_is_a_manifest_error_naming_the_fault(tmp_path, manifest, message):
    _write(tmp_path, {"x.py": "", "other/x.py": "", "notes.txt": "", "manifest.py": manifest})
    with pytest.raises(ManifestError, match=message):
        read_manifest(tmp_path / "manifest.py")


# ----- each image check fails when it should -----


def _image(tmp_path, files):
    _write(tmp_path / "src", files)
    return [Entry(tmp_path / "src" / rel, rel) for rel in files]


def test_a_module_that_does_not_compile_is_named(tmp_path):
    entries = _image(tmp_path, {"ok.py": "X = 1\n", "bad.py": "def f(x):\n    match x:\n        case 1:\n            return 2\n"})
    with pytest.raises(ImageError) as caught:
        compile_image(entries, tmp_path / "out", MPY_CROSS)
    assert [fault.split(" ")[0] for fault in caught.value.faults] == ["bad.py"]


def test_a_module_that_does_not_import_under_micropython_is_named(tmp_path):
    entries = _image(tmp_path, {"a.py": "import b\n", "c.py": "import dataclasses\n"})
    (tmp_path / "src" / "b.py").write_text("")  # among the sources, but not in the image
    compile_image(entries, tmp_path / "out", MPY_CROSS)
    with pytest.raises(ImageError) as caught:
        import_under_micropython(tmp_path / "out", ["a", "c"], MICROPYTHON)
    assert "FAIL a" in str(caught.value) and "FAIL c" in str(caught.value)


def test_an_import_from_outside_the_image_is_reported_and_micropython_builtins_are_not(tmp_path, tree):
    entries = _image(tmp_path, {
        "protocol/__init__.py": "",
        "protocol/link.py": "import struct\nfrom micropython import const\nimport numpy\n"
        "def later():\n    from protocol import codec\n",
    })
    found = outside_imports(entries, tree)
    assert [line.split(": ", 1)[1] for line in found] == [
        "imports numpy, neither in the image nor a MicroPython built-in",
        "imports protocol.codec, neither in the image nor a MicroPython built-in",
    ]


def test_a_cpython_only_branch_is_not_an_outside_import(tmp_path, tree):
    entries = _image(tmp_path, {
        "protocol/__init__.py": 'import sys\nif sys.implementation.name != "micropython":\n    import construct\n',
    })
    assert outside_imports(entries, tree) == []


def test_a_module_the_entry_point_needs_but_the_manifest_lacks_is_reported(tree):
    entries = [e for e in read_manifest(IMAGES["robot"].manifest) if e.module != "protocol.telemetry"]
    assert missing_modules(entries, ("firmware.robot",), tree) == [
        "protocol.telemetry (needed by firmware.robot) is not in the manifest"
    ]
    assert missing_modules(entries, ("firmware.nothing",), tree) == [
        "firmware.nothing (needed by an entry point) is not in the manifest"
    ]
