"""`uavbench bench`, `report` and `export`: an experiment into the results store, its HTML report, its rows
for pandas."""

from __future__ import annotations

import json

from solvers.errors import InputError

from .args import (
    RESULTS,
    output_file,
    positive,
    scheduler,
)


def cmd_bench(args) -> int:
    from ..runner.run import run
    from ..runner.summary import print_summary

    if args.scheduler is not None and args.executor != "dask":
        raise InputError("--scheduler", "", "a Dask scheduler is used only with --executor dask")

    name, db = run(
        args.experiment,
        args.executor,
        args.jobs,
        args.scheduler,
        args.force,
        args.results,
        progress=not args.no_progress,
    )
    print_summary(db, name)
    print(f"\nresults: {db}")
    return 0


def cmd_report(args) -> int:
    from ..report import write_report

    index = write_report(args.experiment, args.results, args.out)
    print(f"report: {index}")
    return 0


def cmd_export(args) -> int:
    from ..runner.run import experiment_name, experiment_store
    from ..runner.store import JSON_COLUMNS

    args.experiment = experiment_name(args.experiment)
    df = experiment_store(args.experiment, args.results).frame(args.experiment)
    for col in JSON_COLUMNS:  # nested fields as JSON text: every reader can load them
        df[col] = df[col].map(json.dumps)
    out = args.out or f"{args.experiment}.{args.format}"
    if args.format == "csv":
        df.to_csv(out, index=False)
    else:
        df.to_parquet(out, index=False)
    print(f"{len(df)} rows -> {out}")
    return 0


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("bench", help="run an experiment into the results store (what `make bench` runs)")
    c.add_argument(
        "experiment",
        nargs="?",
        default="default",
        help="experiment name in benchmark/experiments/ or a TOML file (default: default)",
    )
    c.add_argument("-j", "--jobs", type=positive(int, 1024), help="jobs at a time (default: all cores)")
    c.add_argument("--executor", choices=("local", "dask"), default="local")
    c.add_argument(
        "--scheduler",
        type=scheduler,
        metavar="tcp://HOST:PORT",
        help="an existing Dask scheduler (with --executor dask)",
    )
    c.add_argument("--force", action="store_true", help="rerun jobs already stored")
    c.add_argument("--results", **RESULTS)
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(run=cmd_bench)
    c = sub.add_parser("report", help="write the HTML report of an experiment from the results store")
    c.add_argument("experiment", nargs="?", default="default")
    c.add_argument("--results", **RESULTS)
    c.add_argument("--out", metavar="DIR", help="output folder (default: ./reports/EXPERIMENT)")
    c.set_defaults(run=cmd_report)
    c = sub.add_parser("export", help="write an experiment's results as CSV or Parquet")
    c.add_argument("--experiment", default="default")
    c.add_argument("--format", choices=("csv", "parquet"), default="csv")
    c.add_argument("--out", type=output_file(".csv", ".parquet"), metavar="FILE")
    c.add_argument("--results", **RESULTS)
    c.set_defaults(run=cmd_export)
