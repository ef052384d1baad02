"""Run the issue-7 benchmarks: (a) batch evaluator vs the naive python-control loop, (b) the twin (bench/twin.py,
when present), (c) peak memory for 10^6 candidates.

    python bench/run.py [--runs 5] [--naive-count 100] [--memory-count 1000000] [--skip-twin] [--skip-memory]
"""

import argparse
import importlib.util
import platform
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import evaluator  # noqa: E402
import memory  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="timed runs per figure (median; default 5)")
    parser.add_argument("--naive-count", type=int, default=100, help="candidates run through the naive loop")
    parser.add_argument("--memory-count", type=int, default=1_000_000, help="candidates of the memory run")
    parser.add_argument("--skip-twin", action="store_true", help="do not run bench/twin.py")
    parser.add_argument("--skip-memory", action="store_true", help="do not run the memory benchmark")
    args = parser.parse_args(argv)
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{platform.processor() or platform.platform()}")
    status = evaluator.main(["--runs", str(args.runs), "--naive-count", str(args.naive_count)])
    twin = HERE / "twin.py"
    if args.skip_twin:
        pass
    elif twin.exists():
        spec = importlib.util.spec_from_file_location("bench_twin", twin)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        status = max(status, module.main(["--runs", str(args.runs)]) or 0)
    else:
        print("twin: bench/twin.py not present, skipped")
    if not args.skip_memory:
        memory.main(["--count", str(args.memory_count)])
    return status


if __name__ == "__main__":
    raise SystemExit(main())
