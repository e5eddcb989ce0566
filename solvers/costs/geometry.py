"""Obstacle geometry: when does a straight move collide with an obstacle?

Two readings, one per cost model:

* strict (grid, euclidean): the closed segment must keep at least `clearance` from every obstacle; with
  clearance 0 it must not touch one.
* grazing (visibility): with clearance 0 a segment may touch an obstacle (pass a wall's end point or a
  point obstacle, run along a polygon's edge or touch its vertex from outside) but may not enter a
  polygon, cross a wall, or run along a wall over a positive length (a wall has no outside to run along);
  a segment passing straight through a vertex where two walls join counts as crossing. With clearance > 0
  it may come exactly to `clearance`.

Obstacles that touch are one barrier: walls that join or cross (a chain, a closed ring, an X), a wall
ending on a polygon's corner or edge, polygons that meet at a corner (as GIS snapping draws them) must
not let a grazing path slip through the zero-width joint, so each such group is united and thickened
into a polygon by `WALL_EPS` (1e-6 m); lone straight walls and lone polygons stay exact (polygons that
share an edge are already one by their union). Lengths around a thickened group are therefore exact to
about 1e-6 m.
"""

from __future__ import annotations

import numpy as np
import shapely

TOL = 1e-9
WALL_EPS = 1e-6


def as_lines(segments: np.ndarray) -> np.ndarray:
    """(k, 2, 2) array of segment end points -> array of shapely LineStrings."""
    return shapely.linestrings(np.asarray(segments, dtype=float))


def polyline_segments(points: np.ndarray) -> np.ndarray:
    """(m, 2) polyline -> (m-1, 2, 2) segments, dropping zero-length ones."""
    p = np.asarray(points, dtype=float)
    seg = np.stack([p[:-1], p[1:]], axis=1)
    return seg[np.any(seg[:, 0] != seg[:, 1], axis=1)]


class Obstacles:
    """The obstacles of a map, indexed for fast vectorised collision queries."""

    def __init__(self, geometries, clearance: float = 0.0):
        self.geometries = list(geometries)
        self.clearance = float(clearance)
        # merged parts: overlapping polygons become one, walls that join become one line
        areal = [g for g in self.geometries if shapely.area(g) > 0]
        linear = [g for g in self.geometries if shapely.get_dimensions(g) == 1]
        parts = list(shapely.get_parts(shapely.union_all(areal))) if areal else []
        if linear:
            parts += list(shapely.get_parts(shapely.line_merge(shapely.union_all(linear))))
        parts += [g for g in self.geometries if shapely.get_dimensions(g) == 0]
        parts = _barriers([g for g in parts if not g.is_empty])
        self.parts = np.array(parts, dtype=object)
        self.tree = shapely.STRtree(self.parts)
        self.areal = shapely.area(self.parts) > 0

    def __len__(self) -> int:
        return len(self.geometries)

    def point_blocked(self, xy: np.ndarray) -> np.ndarray:
        """Which points lie on an obstacle or within clearance of one (strict reading)."""
        return self.segments_blocked(np.repeat(np.asarray(xy, float)[:, None, :], 2, axis=1), grazing=False)

    def segments_blocked(self, segments: np.ndarray, grazing: bool = False) -> np.ndarray:
        """Boolean mask over (k, 2, 2) segments: True where the move collides (see module docstring)."""
        segments = np.asarray(segments, dtype=float)
        blocked = np.zeros(len(segments), dtype=bool)
        if not len(segments) or not len(self.parts):
            return blocked
        degenerate = np.all(segments[:, 0] == segments[:, 1], axis=1)
        geoms = np.where(degenerate, shapely.points(segments[:, 0]), as_lines(segments))
        c = self.clearance
        if c > 0 or not grazing:
            slack = 1e-7 if grazing else TOL  # grazing may come exactly to the clearance
            kind = {"predicate": "dwithin", "distance": c - slack} if c > 0 else {"predicate": "intersects"}
            if len(geoms) > 4 * len(self.parts):  # many segments, few obstacles: prepare each obstacle once
                _, idx = shapely.STRtree(geoms).query(self.parts, **kind)  # (the predicates are symmetric)
            else:
                idx, _ = self.tree.query(geoms, **kind)
            blocked[idx] = True
        else:
            gi, oi = self.tree.query(geoms, predicate="intersects")
            obstacle, wall = self.parts[oi], ~self.areal[oi]
            # a polygon blocks when the segment enters its interior; a wall when the segment crosses it
            # or runs along it over a positive length (touching its end point is grazing)
            enters = ~wall & ~shapely.touches(geoms[gi], obstacle)
            crosses = wall & shapely.crosses(geoms[gi], obstacle)
            along = np.zeros(len(gi), dtype=bool)
            along[wall] = shapely.length(shapely.intersection(geoms[gi[wall]], obstacle[wall])) > TOL
            blocked[gi[enters | crosses | along]] = True
        return blocked


def _barriers(parts: list) -> list:
    """Each group of touching parts as one thickened polygon (see above); a lone part as it is, but for a
    wall that bends (a chain of segments), which is thickened too so that no path slips through a joint."""
    if not parts:
        return []
    tree = shapely.STRtree(parts)
    group = list(range(len(parts)))

    def root(i):
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    for a, b in zip(*tree.query(parts, predicate="intersects")):
        group[root(a)] = root(b)
    members: dict[int, list] = {}
    for i, part in enumerate(parts):
        members.setdefault(root(i), []).append(part)
    out = []
    for chain in members.values():
        bent = shapely.get_dimensions(chain[0]) == 1 and len(shapely.get_coordinates(chain[0])) > 2
        if len(chain) == 1 and not bent:
            out.append(chain[0])
        else:
            out.append(shapely.union_all(chain).buffer(WALL_EPS, cap_style="flat", join_style="mitre"))
    return out
