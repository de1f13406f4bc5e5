"""Run every benchmark module, or only those named: `python -m benchmarks protocol sim_radio`.
`--import-only` imports them all and runs nothing (make test uses it to keep them in step).
"""

import importlib
import pkgutil
import sys
import time

import benchmarks


def main(argv: list[str]) -> int:
    names = sorted(
        info.name[len("bench_") :]
        for info in pkgutil.iter_modules(benchmarks.__path__)
        if info.name.startswith("bench_")
    )
    if argv == ["--import-only"]:
        for name in names:
            importlib.import_module(f"benchmarks.bench_{name}")
        print(f"benchmarks: {len(names)} modules import")
        return 0
    wanted = argv or names
    unknown = [name for name in wanted if name not in names]
    if unknown:
        print(f"benchmarks: unknown {', '.join(unknown)} (have: {', '.join(names)})", file=sys.stderr)
        return 2
    for name in wanted:
        print(f"\n## {name}\n", flush=True)
        started = time.perf_counter()
        importlib.import_module(f"benchmarks.bench_{name}").main()
        print(f"\n({name}: {time.perf_counter() - started:.1f} s wall)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
