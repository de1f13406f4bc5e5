"""Find the portable modules (first line `# portable`) and check them with mpy-cross.

Portable code runs on the robot's and the wireless board's microcontroller as well as under
CPython; this script is the syntax half of that promise (the test half is mpy_test_runner.py).
It does not run anything under MicroPython itself.
"""

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = "# portable"
SOURCE_DIRS = ("protocol", "drivers", "basestation", "firmware", "sim_radio", "sim", "host_ai", "tests", "tools")


def portable_files(root: Path = ROOT) -> list[Path]:
    found = []
    for top in SOURCE_DIRS:
        for path in sorted((root / top).rglob("*.py")):
            with path.open(encoding="utf-8") as handle:
                if handle.readline().startswith(MARKER):
                    found.append(path)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compile", metavar="MPY_CROSS", help="compile each file with this mpy-cross")
    args = parser.parse_args()
    files = portable_files()
    if not args.compile:
        for path in files:
            print(path.relative_to(ROOT))
        return 0
    failures = 0
    with tempfile.TemporaryDirectory() as out_dir:
        for path in files:
            out = Path(out_dir) / (path.stem + ".mpy")
            result = subprocess.run(
                [args.compile, "-o", str(out), str(path)], capture_output=True, text=True
            )
            if result.returncode != 0:
                failures += 1
                sys.stderr.write(f"mpy-cross failed on {path.relative_to(ROOT)}:\n{result.stderr}")
    print(f"mpy-cross: {len(files) - failures}/{len(files)} portable files compile")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
