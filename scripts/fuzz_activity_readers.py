"""A longer fuzz run of the activity readers: random inputs for SECONDS per reader, counting the
inputs tried, the documented errors (ActivityFormatError, RulesError) and anything else;
the ``uncategorised`` target also checks that the listing's entries add up to its total.

    python scripts/fuzz_activity_readers.py 170            # 170 s per reader
    python scripts/fuzz_activity_readers.py 30 --readers csv,rules

Prints one JSON object: per reader the inputs, the documented errors, the other exceptions (by
type, with one example message each) and the slowest input's seconds. Exits 1 if any other
exception was seen. The readers' targets and their strategies are in tests/activity_fuzz.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as seed_
from hypothesis import strategies as st

from activity_fuzz import TARGETS as READERS
from activity_fuzz import exports
from irlkit.activity.buckets import ActivityFormatError
from irlkit.activity.categories import RulesError
from irlkit.activity.localtime import LocalClock
from irlkit.activity.reader import buckets_from_json
from irlkit.activity.uncategorised import uncategorised_time

DOCUMENTED = (ActivityFormatError, RulesError)


def uncategorised_target(obj: Any) -> None:
    """``activity uncategorised`` on a random export: its entries add up to its total."""
    res = uncategorised_time(buckets_from_json(obj), clock=LocalClock("Europe/Berlin"))
    total = sum(e.minutes for e in res.entries)
    want = res.uncategorised_minutes
    assert abs(total - want) <= 1e-6 * max(1.0, want), f"entries {total} != total {want}"
    assert all(e.minutes > 0 for e in res.entries), res.entries


#: The readers' targets (tests/activity_fuzz.py) and the uncategorised listing's.
TARGETS = {**READERS, "uncategorised": (uncategorised_target, (exports(),))}


def fuzz(name: str, seconds: float, seed: int) -> dict[str, Any]:
    target, strategies = TARGETS[name]
    counts: dict[str, Any] = {"inputs": 0, "documented_errors": 0, "other": {}, "slowest_s": 0.0}
    deadline = time.monotonic() + seconds

    @settings(
        max_examples=10**9,
        deadline=None,
        database=None,
        derandomize=False,
        phases=[Phase.generate],  # no shrinking: the end of the budget is raised as _Done
        suppress_health_check=list(HealthCheck),
    )
    @given(st.tuples(*strategies))
    def run(args: tuple[Any, ...]) -> None:
        if time.monotonic() > deadline:
            raise _Done
        counts["inputs"] += 1
        t = time.perf_counter()
        try:
            target(*args)
        except DOCUMENTED:
            counts["documented_errors"] += 1
        except Exception as e:  # the finding: anything undocumented
            kind = type(e).__name__
            entry = counts["other"].setdefault(kind, {"count": 0, "example": str(e)[:200]})
            entry["count"] += 1
        counts["slowest_s"] = max(counts["slowest_s"], time.perf_counter() - t)

    run = seed_(seed)(run)
    try:
        run()
    except _Done:
        pass
    return counts


class _Done(Exception):
    pass


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("seconds", type=float, help="seconds per reader")
    p.add_argument("--readers", default=",".join(sorted(TARGETS)), help="comma-separated")
    p.add_argument("--seed", type=int, default=0, help="seed of the random inputs")
    args = p.parse_args(argv)
    names = [n for n in args.readers.split(",") if n]
    unknown = set(names) - set(TARGETS)
    if unknown:
        p.error(f"unknown readers {sorted(unknown)}; choose from {', '.join(sorted(TARGETS))}")
    out = {"seconds_per_reader": args.seconds, "seed": args.seed}
    for n in names:
        out[n] = fuzz(n, args.seconds, args.seed)
        print(f"{n}: {out[n]['inputs']} inputs", file=sys.stderr, flush=True)
    print(json.dumps(out, indent=1))
    return 1 if any(out[n]["other"] for n in names) else 0


if __name__ == "__main__":
    raise SystemExit(main())
