"""The referee's map: seven waypoints, one task 50 m from the depot (a round trip of exactly 100 m, the
optimum f2 with N_v = 2), with a flight limit; and the referee's forged claim "f2 > 1e20" on it."""

from benchmark.library.readers import read_instance
from solvers.bounds import checker
from solvers.energy import Airframe
from solvers.problem import Problem

XY = [(0, 0), (50, 0), (10, 0), (0, 10), (-10, 0), (0, -10), (5, 5)]  # the depot, then six tasks
FAR = 0  # the task 50 m away, by task position
TRIP = 100.0  # its round trip: the longest route of every solution
HAIR = 5e-10
SPEED = 20.0
POWER = Airframe().power(SPEED)


def write_map(tmp_path, distance: float, kind: str) -> str:
    """The referee's map with a flight limit of `distance` m, as max_flight_time or as a battery."""
    limit = (
        f"max_flight_time = {distance / SPEED!r}"
        if kind == "time"
        else f"battery_wh = {distance * POWER / (3600 * SPEED)!r}"
    )
    points = ", ".join(f"{{ id = {k + 1}, x = {x}, y = {y} }}" for k, (x, y) in enumerate(XY))
    path = tmp_path / f"referee-{kind}-{distance!r}.toml"
    path.write_text(
        f'name = "referee7"\nwaypoints = [{points}]\n[map]\nmodel = "euclidean"\n'
        "bounds = [-20, -20, 60, 20]\n"
        f"[depots]\nstart = 1\nend = 1\n[fleet]\nsizes = [2]\nspeed = {SPEED}\n{limit}\n"
    )
    return str(path)


def referee_map(tmp_path, distance: float, kind: str) -> Problem:
    return Problem.from_instance(read_instance(write_map(tmp_path, distance, kind)), cache=False)


def forged(p: Problem, **fields) -> dict:
    """A certificate's fields claiming "f2 > 1e20" with one huge dual on the far task: exact lengths
    (delta = 1/unit) and a coarse table grain."""
    pi = [0] * len(p.tasks)
    pi[FAR] = 10**45
    unit = 10**12
    return {"n_uavs": 2, "bound": str(10**20), "unit": unit, "delta": f"1/{unit}", "grain": 10**9, "pi": pi,
            "matrix": checker.matrix_digest(p.matrix), **fields}  # fmt: skip
