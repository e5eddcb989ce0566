"""Dynamic missions in the report: each UAV's timeline beside the obstacles' windows, and an animated SVG
(SMIL, plays in any browser, no script) of the UAVs flying their timed paths among the moving obstacles."""

from __future__ import annotations

from xml.sax.saxutils import escape

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import shapely  # noqa: E402

from solvers.problem import Problem  # noqa: E402

COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]


def plot_timeline(problem: Problem, routes, path: str, title: str = "") -> None:
    """Per UAV a bar of flight (colour) and hover (grey) with its waypoint arrivals (ticks) and end (dot);
    below, every dynamic obstacle's active windows."""
    inst, paths = problem.instance, [problem.timed_path(r) for r in routes]
    rows = len(paths) + len(inst.dynamic)
    fig, ax = plt.subplots(figsize=(8, 0.45 * rows + 1.4), dpi=110)
    for u, (route, p) in enumerate(zip(routes, paths)):
        y = rows - 1 - u
        for (x0, y0, t0), (x1, y1, t1) in zip(p[:-1], p[1:]):
            hover = (x0, y0) == (x1, y1)
            ax.barh(y, t1 - t0, left=t0, height=0.5, color="0.75" if hover else COLORS[u % 8], lw=0)
        t, marks = 0.0, []
        for a, b in zip(route, route[1:]):
            t = problem.timed.arrive(a, b, t)
            marks.append(t)
        ax.plot(marks[:-1], [y] * (len(marks) - 1), "|", color="black", ms=10)
        ax.plot(marks[-1:], [y], "o", color="black", ms=5)
    horizon = max([p[-1, 2] for p in paths] + [1e-9])
    for k, d in enumerate(inst.dynamic):
        y = len(inst.dynamic) - 1 - k
        for on, off in d.active or ((0.0, horizon * 1.05),):
            ax.barh(y, min(off, horizon * 1.05) - on, left=on, height=0.5, color="#444", alpha=0.5, lw=0)
    labels = [f"UAV {u + 1}" for u in range(len(paths))] + [
        f"obstacle {k}" + (" (moving)" if d.track else "") for k, d in enumerate(inst.dynamic)
    ]
    ax.set_yticks(range(rows), labels[::-1])
    ax.set_xlim(0, horizon * 1.05)
    ax.set_xlabel("time (s) · colour: flight, grey: hover, | waypoint reached, ● end depot")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="x", lw=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def animate_svg(problem: Problem, routes, path: str, title: str = "", seconds: float = 8.0) -> None:
    """An SVG whose SMIL animations replay the mission in `seconds` (looping): UAVs as dots along their
    timed paths, static obstacles grey, dynamic ones red, shown during their windows and translated along
    their tracks."""
    inst, paths = problem.instance, [problem.timed_path(r) for r in routes]
    x0, y0, x1, y1 = inst.bounds
    horizon = max([p[-1, 2] for p in paths] + [d.events()[-1] for d in inst.dynamic if d.events()] + [1e-9])
    scale = 600.0 / max(x1 - x0, y1 - y0)
    width, height = (x1 - x0) * scale + 20, (y1 - y0) * scale + 40

    def pt(x, y):
        return f"{(x - x0) * scale + 10:.2f},{(y1 - y) * scale + 30:.2f}"

    def shape(g, fill, stroke):
        if isinstance(g, shapely.Polygon):
            return (
                f'<polygon points="{" ".join(pt(*c) for c in g.exterior.coords)}" {fill} stroke="{stroke}"/>'
            )
        coords = list(g.coords)
        if len(coords) == 1:
            x, y = pt(*coords[0]).split(",")
            return f'<circle cx="{x}" cy="{y}" r="3" {fill} stroke="{stroke}"/>'
        line = " ".join(pt(*c) for c in coords)
        return f'<polyline points="{line}" fill="none" stroke-width="4" stroke="{stroke}"/>'

    def key_times(times):
        return ";".join(f"{min(max(t / horizon, 0.0), 1.0):.5f}" for t in times)

    dur = f'dur="{seconds:g}s" repeatCount="indefinite"'
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
           f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="sans-serif">',
           f'<rect width="100%" height="100%" fill="white"/><text x="10" y="18" font-size="12">'
           f'{escape(title)} · {horizon:.3g} s of mission in {seconds:g} s</text>']  # fmt: skip
    for g in inst.obstacles:
        out.append(shape(g, 'fill="#999"', "#555"))
    for d in inst.dynamic:
        anim = []
        if d.track:
            ts = [0.0, *[t for t, _, _ in d.track if 0 < t < horizon], horizon]
            offs = [d.offset(t) for t in ts]
            vals = ";".join(f"{dx * scale:.2f},{-dy * scale:.2f}" for dx, dy in offs)
            anim.append(f'<animateTransform attributeName="transform" type="translate" values="{vals}" '
                        f'keyTimes="{key_times(ts)}" {dur}/>')  # fmt: skip
        if d.active:
            ts, vals = [0.0], ["1" if d.present(0.0) else "0"]
            for on, off in d.active:
                ts += [on, on, off, off]
                vals += ["0", "1", "1", "0"]
            ts.append(horizon)
            vals.append(vals[-1])
            keep = [i for i, t in enumerate(ts) if t <= horizon]
            shown, kt = ";".join(vals[i] for i in keep), key_times([ts[i] for i in keep])
            anim.append(f'<animate attributeName="opacity" values="{shown}" '
                        f'keyTimes="{kt}" calcMode="discrete" {dur}/>')  # fmt: skip
        body = shape(d.geometry, 'fill="#d62728" fill-opacity="0.55"', "#a00")
        out.append(f"<g>{body}{''.join(anim)}</g>")
    for u, p in enumerate(paths):
        color = COLORS[u % 8]
        out.append(f'<polyline points="{" ".join(pt(x, y) for x, y, _ in p)}" fill="none" stroke="{color}" '
                   'stroke-width="1.5" stroke-dasharray="4 3"/>')  # fmt: skip
        ts = [*p[:, 2], horizon]
        xs = [pt(x, y) for x, y, _ in p] + [pt(*p[-1, :2])]
        cx = ";".join(v.split(",")[0] for v in xs)
        cy = ";".join(v.split(",")[1] for v in xs)
        kt = key_times(ts)
        out.append(f'<circle r="6" fill="{color}" stroke="black"><title>UAV {u + 1}</title>'
                   f'<animate attributeName="cx" values="{cx}" keyTimes="{kt}" {dur}/>'
                   f'<animate attributeName="cy" values="{cy}" keyTimes="{kt}" {dur}/></circle>')  # fmt: skip
    for k, wid in enumerate(inst.ids):
        x, y = pt(*inst.xy[k]).split(",")
        mark = "#c00" if k in (inst.start, inst.end) else "black"
        out.append(f'<circle cx="{x}" cy="{y}" r="3" fill="{mark}"/><text x="{float(x) + 4:.1f}" '
                   f'y="{float(y) - 4:.1f}" font-size="10">{wid}</text>')  # fmt: skip
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out))
