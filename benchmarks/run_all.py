"""Run every benchmark in this folder with its default settings (`make bench`), one after the
other (they measure speed, so never two at once), and print each one's figures.

    .venv/bin/python benchmarks/run_all.py [--only NAME ...]

Exits 1 if any benchmark failed, after running the others.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# Quick ones first; crop_effect trains the vision-only model for each crop (minutes).
ORDER = (
    "bench_inference",
    "bench_ego_step",
    "bench_sim",
    "bench_objectdata",
    "bench_ingest",
    "bench_ros1_reader",
    "crop_effect",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--only", nargs="*", choices=ORDER, help="run just these")
    args = parser.parse_args()
    failed = []
    for name in args.only or ORDER:
        print(f"== {name}", flush=True)
        started = time.perf_counter()
        run = subprocess.run([sys.executable, str(HERE / f"{name}.py")], check=False)
        print(f"== {name}: {time.perf_counter() - started:.0f} s, exit {run.returncode}\n")
        if run.returncode:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
