"""WGS84 longitude/latitude <-> the local metric plane of a mission, with pyproj.

An azimuthal equidistant projection centred on the origin (the start depot): distances from the centre
are exact, and between two points the planar distance differs from the geodesic (pyproj's Geod) by at
most 0.09 ppm within 5 km of the centre, 0.35 ppm within 10 km, 9 ppm within 50 km (measured at 0, 47 and
70 deg N; `tests/test_geo.py` checks the first two); lon/lat -> metres -> lon/lat returns within 1e-5
mm. UTM (-390 .. +190 ppm across a zone) and Web Mercator (+48 % at 47 deg N) are not used for distances.
x is east, y north, in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pyproj
import shapely


@dataclass(frozen=True)
class Projection:
    lat: float
    lon: float
    alt: float = 0.0  # metres above mean sea level at the origin (the home position's altitude)

    @cached_property
    def _forward(self) -> pyproj.Transformer:
        local = pyproj.CRS.from_dict(
            {"proj": "aeqd", "lat_0": self.lat, "lon_0": self.lon, "datum": "WGS84", "units": "m"}
        )
        return pyproj.Transformer.from_crs("EPSG:4326", local, always_xy=True)

    @property
    def origin(self) -> tuple[float, float, float]:
        return (self.lat, self.lon, self.alt)

    def to_local(self, lonlat: np.ndarray) -> np.ndarray:
        """(n, 2) longitude, latitude in degrees -> (n, 2) x, y in metres."""
        lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        x, y = self._forward.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([x, y])

    def to_geo(self, xy: np.ndarray) -> np.ndarray:
        """(n, 2) x, y in metres -> (n, 2) longitude, latitude in degrees."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        lon, lat = self._forward.transform(xy[:, 0], xy[:, 1], direction="INVERSE")
        return np.column_stack([lon, lat])

    def geometry_to_local(self, geom: shapely.Geometry) -> shapely.Geometry:
        """A lon/lat geometry in the plane. Its edges are straight in lon/lat (RFC 7946) and a projected
        straight segment drifts from them by ~23 mm over 1 km, growing with the square of the length: they
        are cut into pieces of at most DENSIFY degrees first (~220 m, under 1 mm of drift)."""
        dense = shapely.segmentize(geom, DENSIFY)
        return shapely.transform(dense, lambda c: self.to_local(c))


DENSIFY = 2e-3  # degrees: the longest edge projected as one straight segment
