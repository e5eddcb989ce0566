"""`uavbench perf` and `quality`: the performance and quality benchmarks."""

from __future__ import annotations

from ..runner.experiment import MAX_SECONDS
from .args import (
    output_file,
    param,
    positive,
)


def cmd_perf(args) -> int:
    from ..perf import main as perf_main

    return perf_main(args)


def cmd_quality(args) -> int:
    from ..quality import main as quality_main

    return quality_main(args)


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("perf", help="performance benchmarks (what `make perf` runs)")
    c.add_argument(
        "--repeats", type=positive(int, 1000), default=5, help="runs per figure; medians are reported"
    )
    c.add_argument(
        "--exact-limit",
        type=positive(float, MAX_SECONDS),
        default=60.0,
        metavar="T",
        help="seconds per solve in the exact-frontier table (default 60)",
    )
    c.add_argument(
        "--exact-instances",
        type=positive(int, 1000),
        default=5,
        metavar="K",
        help="random instances per size in the exact-frontier table; medians are reported (default 5)",
    )
    c.add_argument(
        "--only",
        action="append",
        choices=("aco", "dp", "dynamic", "colony", "candidates", "frontier", "grid"),
        help="run only these tables (repeatable; default: all)",
    )
    c.add_argument(
        "--json-out",
        type=output_file(".json"),
        metavar="FILE.json",
        help="also write the tables' numbers, command, machine, commit and date as JSON",
    )
    c.set_defaults(run=cmd_perf)
    c = sub.add_parser("quality", help="min-max gaps of a solver to the best known values (a benchmark)")
    c.add_argument("--solver", default="ortools", help="solver name (default: ortools)")
    c.add_argument(
        "--suite",
        action="append",
        choices=("mtsplib", "mils200", "seed", "fronts", "exact", "bounds", "limits", "dynamic"),
        required=True,
    )
    c.add_argument(
        "--time-limit", type=positive(float, MAX_SECONDS), default=10.0, metavar="T", help="seconds a run"
    )
    c.add_argument("-j", "--jobs", type=positive(int, 1024), default=2, help="parallel processes (default 2)")
    c.add_argument("--param", type=param, action="append", metavar="KEY=VALUE", help="solver parameter")
    c.add_argument(
        "--json-out",
        type=output_file(".json"),
        metavar="FILE.json",
        help="also write the printed rows, command, machine, commit and date as JSON",
    )
    c.set_defaults(run=cmd_quality)
