"""Both certificate checkers on the shipped certificates (`instances/bounds/`): labels made, seconds and
labels per second of the compiled checker on each whole certificate, and of the plain reference checker
on its first `--plain-labels` labels (its rate; the whole of the small ones, then the ratio of the
times).

    python -m benchmark.checkers [--plain-labels N] [NAME ...]
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import time
from pathlib import Path

from solvers.bounds import checker, claims, fast_checker
from solvers.errors import InputError
from solvers.problem import Problem

from .library.readers import read_instance

INSTANCES = Path(__file__).resolve().parent.parent / "instances"


def _cases(names):
    with open(INSTANCES / "references.csv", newline="") as f:
        for r in csv.DictReader(f):
            path = r.get("lower_bound_certificate")
            if path and (not names or Path(path).stem in names):
                yield Path(path).stem, INSTANCES / r["file"], INSTANCES / path


def _plain(problem, claim, cap: int) -> tuple[str, float, float]:
    """(labels, seconds, labels per second) of the plain checker, stopped after `cap` labels."""
    t0 = time.perf_counter()
    try:
        checker.verify(problem, claim, max_labels=cap)
        return "all", time.perf_counter() - t0, None
    except InputError:
        seconds = time.perf_counter() - t0
        return f"{cap:,}", seconds, cap / seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmark.checkers")
    parser.add_argument("names", nargs="*", help="certificates by name (eil76-m3); default: all")
    parser.add_argument("--plain-labels", type=int, default=300_000, help="plain checker labels (0: none)")
    args = parser.parse_args(argv)
    print("| certificate | compiled: labels | s | labels/s | plain: labels | s | labels/s | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for name, instance, path in sorted(_cases(args.names)):
        claim = claims.read(path)
        model = json.loads(path.read_text()).get("model") or None
        problem = Problem.from_instance(read_instance(instance), model)
        t0 = time.perf_counter()
        verdict = fast_checker.verify(problem, claim)
        seconds = time.perf_counter() - t0
        rate = verdict.labels / seconds
        row = [name, f"{verdict.labels:,}", f"{seconds:.1f}", f"{rate:,.0f}"]
        if args.plain_labels:
            labels, plain_seconds, plain_rate = _plain(problem, claim, args.plain_labels)
            if plain_rate is None:  # the whole certificate: the ratio of the times
                row += [labels, f"{plain_seconds:.1f}", "", f"{plain_seconds / seconds:.0f}x (whole)"]
            else:
                row += [labels, f"{plain_seconds:.1f}", f"{plain_rate:,.0f}", f"{rate / plain_rate:.0f}x"]
        assert verdict.proved, (name, verdict.reason)
        print("| " + " | ".join(row) + " |", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"\npeak memory: {peak:.2f} GB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
