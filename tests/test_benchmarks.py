"""The benchmarks stay in step with the code they measure: every module imports (in a child
process, since nothing under tests/ imports benchmarks/)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_benchmark_module_imports():
    result = subprocess.run([sys.executable, "-m", "benchmarks", "--import-only"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "modules import" in result.stdout
