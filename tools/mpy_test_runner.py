# portable: this runner itself runs under MicroPython
"""Run the portable tests under the real `micropython` command (unix port).

Every tests/**/test_*.py whose first line starts with `# portable` is imported and each of its
top-level `test_*` functions is called with no arguments; a test fails by raising. pytest runs
the same files under CPython. No fixtures, no parametrisation: portable tests are plain asserts.
"""

import os
import sys

MARKER = "# portable"


def _here():
    path = __file__
    cut = path.rfind("/")
    return path[:cut] if cut >= 0 else "."


ROOT = _here() + "/.."


def _is_dir(path):
    try:
        return os.stat(path)[0] & 0x4000 != 0
    except OSError:
        return False


def _walk(top):
    found = []
    for name in sorted(os.listdir(top)):
        path = top + "/" + name
        if _is_dir(path):
            if name != "__pycache__":
                found.extend(_walk(path))
        elif name.startswith("test_") and name.endswith(".py"):
            with open(path) as handle:
                if handle.readline().startswith(MARKER):
                    found.append(path)
    return found


def _module_name(path):
    rel = path[len(ROOT) + 1 :]
    return rel[:-3].replace("/", ".")


def main():
    sys.path.insert(0, ROOT)
    passed = 0
    failed = []
    files = _walk(ROOT + "/tests")
    for path in files:
        name = _module_name(path)
        try:
            module = __import__(name, None, None, ["*"])
        except Exception as exc:
            failed.append((name, "import", exc))
            continue
        for attr in sorted(dir(module)):
            if not attr.startswith("test_"):
                continue
            func = getattr(module, attr)
            if not callable(func):
                continue
            try:
                func()
                passed += 1
            except Exception as exc:
                failed.append((name, attr, exc))
    for name, attr, exc in failed:
        print("FAIL", name + "." + attr, repr(exc))
    print("micropython:", passed, "passed,", len(failed), "failed in", len(files), "files")
    if failed or not passed:
        sys.exit(1)


main()
