"""Route maps: obstacles, waypoints and each UAV's route drawn along its obstacle-avoiding paths."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from solvers.problem import Problem  # noqa: E402


def plot_routes(problem: Problem, routes, path: str, title: str = "") -> None:
    inst = problem.instance
    fig, ax = plt.subplots(figsize=(7, 5.5), dpi=120)
    for g in inst.obstacles:
        if g.geom_type == "Polygon":
            ax.fill(*g.exterior.xy, color="0.55", zorder=1)
        elif g.geom_type == "Point":
            ax.plot(g.x, g.y, "s", color="0.3", ms=6, zorder=1)
        else:
            ax.plot(*g.xy, color="0.3", lw=4, solid_capstyle="butt", zorder=1)
    colors = plt.get_cmap("tab10")
    for u, route in enumerate(routes):
        pts = [problem.costs.path(a, b) for a, b in zip(route, route[1:]) if a != b]
        length = problem.route_length(route)
        for i, p in enumerate(pts):
            ax.plot(
                p[:, 0],
                p[:, 1],
                "-",
                color=colors(u % 10),
                lw=2,
                zorder=2,
                label=f"UAV {u + 1}: {length:.2f} m" if i == 0 else None,
            )
    xy = inst.xy
    ax.scatter(xy[:, 0], xy[:, 1], s=30, color="black", zorder=3)
    for k, wid in enumerate(inst.ids):
        ax.annotate(str(wid), xy[k], textcoords="offset points", xytext=(4, 4), fontsize=8, zorder=4)
    for k, marker in ((inst.start, "^"), (inst.end, "v")):
        ax.scatter(*xy[k], s=140, marker=marker, color="crimson", zorder=4)
    if inst.bounds:
        x0, y0, x1, y1 = inst.bounds
        ax.set_xlim(x0 - 0.5, x1 + 0.5)
        ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or inst.name, fontsize=10)
    if routes:
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
