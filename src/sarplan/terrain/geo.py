"""Coordinate helpers: planning CRS choice and local <-> WGS84 conversions.

The *local* frame of a grid is metres east (x) and north (y) of the grid's
south-west corner, ``grid.origin_xy`` in the planning CRS (``grid.crs``).
All transformers use ``always_xy=True``: longitude/easting first.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

from sarplan.errors import InputError
from sarplan.types import Grid

WGS84 = "EPSG:4326"


@lru_cache(maxsize=64)
def transformer(src: str, dst: str) -> Transformer:
    """A cached ``always_xy`` transformer between two CRS given as strings (WKT ok)."""
    return Transformer.from_crs(CRS.from_user_input(src), CRS.from_user_input(dst), always_xy=True)


def crs_string(crs: CRS) -> str:
    """``"EPSG:32631"`` when the CRS has an authority code, else its WKT."""
    auth = crs.to_authority(min_confidence=90)
    return f"{auth[0]}:{auth[1]}" if auth else crs.to_wkt()


def utm_epsg(lon: float, lat: float) -> int:
    """EPSG code of the WGS84 UTM zone holding (lon, lat): 326zz north, 327zz south.

    Plain 6-degree zones (the Norway/Svalbard exceptions are not applied).
    """
    zone = min(max(int(math.floor((lon + 180.0) / 6.0)) + 1, 1), 60)
    return (32600 if lat >= 0 else 32700) + zone


def planning_crs(crs_field: str, lon: float, lat: float, source: str = "mission file") -> CRS:
    """Resolve ``area.crs``: ``"auto"`` -> UTM zone of (lon, lat); else a projected metric CRS."""
    if crs_field.strip().lower() == "auto":
        if abs(lat) > 84.0:
            raise InputError(
                f"{source}: field 'area.crs': 'auto' picks a UTM zone, which is not defined at "
                f"latitude {lat:.3f} (beyond 84 deg); name a polar CRS, e.g. EPSG:3413 or EPSG:3031"
            )
        return CRS.from_epsg(utm_epsg(lon, lat))
    try:
        crs = CRS.from_user_input(crs_field)
    except CRSError as exc:
        raise InputError(f"{source}: field 'area.crs': {crs_field!r} is not a CRS pyproj knows ({exc})") from None
    if not crs.is_projected:
        raise InputError(
            f"{source}: field 'area.crs': {crs_field!r} is not a projected CRS; planning needs metres "
            "(use 'auto' for the UTM zone, or e.g. EPSG:25831)"
        )
    units = {ax.unit_name.lower() for ax in crs.axis_info[:2]}
    if not units <= {"metre", "meter", "m"}:
        raise InputError(f"{source}: field 'area.crs': {crs_field!r} has axis units {sorted(units)}, not metres")
    return crs


def _need_crs(grid: Grid) -> str:
    if grid.crs is None:
        raise ValueError("this grid is not placed on the map (grid.crs is None): no lon/lat conversion")
    return grid.crs


def local_to_lonlat(grid: Grid, xy: np.ndarray) -> np.ndarray:
    """(n, 2) local metres [x, y] from the SW corner -> (n, 2) WGS84 [lon, lat] degrees."""
    crs = _need_crs(grid)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    lon, lat = transformer(crs, WGS84).transform(xy[:, 0] + grid.origin_xy[0], xy[:, 1] + grid.origin_xy[1])
    return np.column_stack((lon, lat))


def lonlat_to_local(grid: Grid, lon, lat):
    """WGS84 lon/lat (scalars or arrays) -> local metres ``(x_m, y_m)`` from the SW corner."""
    crs = _need_crs(grid)
    x, y = transformer(WGS84, crs).transform(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
    x = np.asarray(x) - grid.origin_xy[0]
    y = np.asarray(y) - grid.origin_xy[1]
    if x.ndim == 0:
        return float(x), float(y)
    return x, y


def transform_lattice(tr: Transformer, xs: np.ndarray, ys: np.ndarray, max_points: int = 1_000_000):
    """Transform the lattice ``xs`` x ``ys`` (1-D, increasing) -> two (len(ys), len(xs)) arrays.

    Above ``max_points`` only every k-th lattice node is transformed exactly and the rest is
    bilinearly interpolated; a map projection is smooth, so over the ~100 m spans this implies
    the error stays far below a millimetre, and 16 M samples take well under a second.
    """
    nx, ny = xs.size, ys.size
    if nx * ny <= max_points or nx < 2 or ny < 2:
        gx, gy = np.meshgrid(xs, ys)
        ox, oy = tr.transform(gx, gy)
        return np.asarray(ox, dtype=float), np.asarray(oy, dtype=float)
    k = int(math.ceil(math.sqrt(nx * ny / max_points)))
    ix = np.unique(np.r_[np.arange(0, nx, k), nx - 1])
    iy = np.unique(np.r_[np.arange(0, ny, k), ny - 1])
    gx, gy = np.meshgrid(xs[ix], ys[iy])
    ox, oy = (np.asarray(a, dtype=float) for a in tr.transform(gx, gy))
    # bilinear interpolation of the coarse lattice, separably along both axes
    fx = np.interp(np.arange(nx), ix, np.arange(ix.size))
    fy = np.interp(np.arange(ny), iy, np.arange(iy.size))
    x0 = np.minimum(fx.astype(np.int64), ix.size - 2)
    y0 = np.minimum(fy.astype(np.int64), iy.size - 2)
    wx = fx - x0
    wy = (fy - y0)[:, None]

    def interp(a: np.ndarray) -> np.ndarray:
        b = a[:, x0] * (1 - wx) + a[:, x0 + 1] * wx  # along x on the coarse rows
        return b[y0] * (1 - wy) + b[y0 + 1] * wy  # then along y

    return interp(ox), interp(oy)
