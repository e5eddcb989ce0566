"""The `uavbench` command line (also `python -m benchmark`): one module per group of commands, each adding
its subcommands (`add`) and holding their code (`cmd_*`).

Bad input (a file, a field, an option) prints one line `SOURCE: FIELD: REASON` and exits 2.
"""

from __future__ import annotations

import argparse
import sys

from solvers.errors import InputError

from .. import __version__
from . import experiments, measure, missions, planner, proofs, solve
from .args import Parser

GROUPS = (missions, solve, proofs, measure, experiments, planner)  # the order of `uavbench --help`


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="uavbench", description="Exact-vs-heuristic benchmark harness for multi-UAV routing.")
    p.add_argument("--version", action="version", version=f"uavbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.add(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as e:
        print(e, file=sys.stderr)
        return 2
    except OSError as e:  # a file or folder that cannot be read or written
        print(f"{e.filename or 'uavbench'}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
