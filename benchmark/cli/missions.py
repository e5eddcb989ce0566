"""`uavbench check`, `costs`, `generate` and `gppc`: instance files, their cost matrices, generated missions
and the leg planner against the GPPC start kit."""

from __future__ import annotations

import json
import sys

import numpy as np

from solvers.errors import InputError
from solvers.instance import MAX_UAVS, MODELS
from solvers.problem import Problem

from ..library.readers import read_instance
from .args import (
    map_size,
    nonnegative,
    output_file,
    positive,
)


def cmd_check(args) -> int:
    failed = 0
    for file in args.files:
        try:
            inst = read_instance(file)
            Problem.from_instance(inst)  # the cost model and dynamic legs: every waypoint reachable
        except InputError as e:
            print(e, file=sys.stderr)
            failed += 1
            continue
        print(
            f"{file}: ok ({inst.n} waypoints, {len(inst.obstacles)} obstacles"
            + (f" and {len(inst.dynamic)} dynamic" if inst.dynamic else "")
            + f", {inst.model} model, fleet sizes {list(inst.fleet.sizes)})"
            + "".join(f"\n  assumed: {d}" for d in inst.defaults)
        )
    return 2 if failed else 0


def cmd_costs(args) -> int:
    inst = read_instance(args.file)
    problem = Problem.from_instance(inst, args.model)
    m = problem.matrix
    if args.json:
        print(json.dumps({"ids": list(inst.ids), "matrix": np.round(m, 9).tolist()}))
    else:
        cells = [[f"{v:.4f}" for v in row] for row in m]
        width = 1 + max(len(c) for c in [*map(str, inst.ids), *(c for row in cells for c in row)])
        print(" " * width + "".join(f"{i:>{width}}" for i in inst.ids))  # at least one space between columns
        for i, row in zip(inst.ids, cells):
            print(f"{i:>{width}}" + "".join(f"{c:>{width}}" for c in row))
    return 0


def cmd_generate(args) -> int:
    from ..library.generate import generate

    w, h = args.map
    text = generate(
        args.waypoints,
        args.obstacles,
        args.seed,
        args.layout,
        w,
        h,
        args.closed,
        tuple(args.fleet),
        args.dynamic,
        args.gates,
    )
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
        inst = read_instance(args.out)  # check what was written, reachability included
        Problem.from_instance(inst)  # dynamic legs included: every waypoint's node clear at all times
        print(f"{args.out}: {inst.n} waypoints, {len(inst.obstacles)} obstacles, {len(inst.dynamic)} dynamic")
    else:
        sys.stdout.write(text)
    return 0


def cmd_gppc(args) -> int:
    from ..gppc import main

    return main(args)


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("check", help="validate instance files (exit 2 on the first bad field of each)")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.set_defaults(run=cmd_check)
    c = sub.add_parser("costs", help="print the waypoint-to-waypoint cost matrix")
    c.add_argument("file", metavar="FILE")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--json", action="store_true", help='print {"ids": [...], "matrix": [[...]]}')
    c.set_defaults(run=cmd_costs)
    c = sub.add_parser("generate", help="write a seeded random mission (TOML) with every waypoint reachable")
    c.add_argument("--waypoints", type=positive(int, 20_000), required=True, metavar="N")
    c.add_argument(
        "--obstacles",
        type=nonnegative(int, 1000),
        default=0,
        metavar="K",
        help="walls and polygons, alternating",
    )
    c.add_argument("--seed", type=nonnegative(int, 2**63 - 1), default=0)
    c.add_argument("--layout", choices=("uniform", "clustered"), default="uniform")
    c.add_argument("--map", type=map_size, default=(100.0, 100.0), metavar="WxH", help="map size in metres")
    c.add_argument("--closed", action="store_true", help="end depot = start depot")
    c.add_argument("--fleet", type=positive(int, MAX_UAVS), nargs="+", default=[2, 4], metavar="N_V")
    c.add_argument(
        "--dynamic",
        type=nonnegative(int, 1000),
        default=0,
        metavar="K",
        help="dynamic obstacles: blinking, moving",
    )
    c.add_argument(
        "--gates",
        type=nonnegative(int, 1000),
        default=0,
        metavar="G",
        help="walls across the map, each with a door a dynamic obstacle shuts twice",
    )
    c.add_argument(
        "--out",
        type=output_file(".toml"),
        metavar="FILE",
        help="write here (and check it) instead of stdout",
    )
    c.set_defaults(run=cmd_generate)
    c = sub.add_parser(
        "gppc", help="check the leg planner against the GPPC dynamic start kit's optimal costs"
    )
    c.add_argument("scenario", help="the kit's scenario (.scen, its patch file beside it)")
    c.add_argument(
        "--queries", type=positive(int, 10**9), default=None, metavar="N", help="only the first N queries"
    )
    c.set_defaults(run=cmd_gppc)
