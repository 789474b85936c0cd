"""Is `make test` slower than an earlier commit's? Compares two runs of the suite test by test.

Each run is pytest's own timing of every test (setup + call + teardown), from a fresh clone
of each commit with its own cold cache, one after the other on a quiet machine:

    INON_CACHE=$(mktemp -d) .venv/bin/inon data fetch --mirror ../shared/ycblanguage
    INON_CACHE=... .venv/bin/python -m pytest -p no:cacheprovider -q \\
        --durations=0 --durations-min=0 > durations-OLD.txt

Then `python benchmarks/compare_test_durations.py durations-OLD.txt durations-NEW.txt` prints
the sums over all tests, over the tests both suites hold (by node id), what each suite has
alone, and the files whose shared tests changed most. A session-scoped fixture's cost falls
on the first test that uses it, in either suite alike as long as the order is the same.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from pathlib import Path

LINE = re.compile(r"^([\d.]+)s (setup|call|teardown)\s+(\S.*)$")


def durations(path: Path) -> dict[str, float]:
    """Seconds per test node id (its setup, call and teardown added up)."""
    per_test: dict[str, float] = defaultdict(float)
    for line in path.read_text().splitlines():
        found = LINE.match(line.strip())
        if found:
            per_test[found.group(3)] += float(found.group(1))
    if not per_test:
        raise SystemExit(f"{path}: no pytest --durations lines (run with --durations=0)")
    return dict(per_test)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="durations of the earlier commit's suite")
    parser.add_argument("new", type=Path, help="durations of this commit's suite")
    parser.add_argument("--files", type=int, default=8, help="files to list each way")
    args = parser.parse_args()
    old, new = durations(args.old), durations(args.new)
    common = sorted(set(old) & set(new))
    only_new, only_old = sorted(set(new) - set(old)), sorted(set(old) - set(new))
    print(f"tests: old {len(old)}, new {len(new)}, in both {len(common)}")
    print(f"all tests: old {sum(old.values()):.1f} s, new {sum(new.values()):.1f} s")
    shared_old, shared_new = sum(old[t] for t in common), sum(new[t] for t in common)
    change = 100 * (shared_new - shared_old) / shared_old
    print(f"tests in both: old {shared_old:.1f} s, new {shared_new:.1f} s ({change:+.1f}%)")
    print(f"only in new: {len(only_new)} tests, {sum(new[t] for t in only_new):.1f} s")
    print(f"only in old: {len(only_old)} tests, {sum(old[t] for t in only_old):.1f} s")
    by_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
    for test in common:
        totals = by_file[test.split("::")[0]]
        totals[0] += old[test]
        totals[1] += new[test]
    ranked = sorted(by_file.items(), key=lambda item: item[1][1] - item[1][0])
    print("files whose tests in both got slower most / faster most:")
    for name, (was, now) in [*reversed(ranked[-args.files :]), *ranked[: args.files]]:
        print(f"  {name}: {was:.1f} -> {now:.1f} s ({now - was:+.1f})")


if __name__ == "__main__":
    main()
