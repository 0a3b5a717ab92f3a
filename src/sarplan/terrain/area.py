"""From the mission file's ``area`` to a grid frame in the planning CRS.

A frame is the grid's geometry without any data: planning CRS, south-west origin,
rows x cols of square cells and, for a polygon area, the polygon (planning CRS).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from sarplan.errors import InputError
from sarplan.mission.schema import Area
from sarplan.terrain.geo import WGS84, crs_string, planning_crs, transformer


@dataclass
class Frame:
    """Grid geometry: ``crs`` None for an unplaced area (local metres, origin 0, 0)."""

    rows: int
    cols: int
    cell_size_m: float
    origin_xy: tuple[float, float] = (0.0, 0.0)
    crs: str | None = None
    polygon: Polygon | None = None  # polygon area in the planning CRS (None: the whole rectangle)
    notes: list[str] = field(default_factory=list)

    @property
    def width_m(self) -> float:
        return self.cols * self.cell_size_m

    @property
    def height_m(self) -> float:
        return self.rows * self.cell_size_m

    def outline(self):
        """Area outline in the planning CRS: the polygon, or the grid rectangle."""
        if self.polygon is not None:
            return self.polygon
        x0, y0 = self.origin_xy
        return shapely.box(x0, y0, x0 + self.width_m, y0 + self.height_m)

    def centres_planning(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) x and y of the cell centres in the planning CRS."""
        xs = self.origin_xy[0] + (np.arange(self.cols) + 0.5) * self.cell_size_m
        ys = self.origin_xy[1] + (np.arange(self.rows) + 0.5) * self.cell_size_m
        return np.meshgrid(xs, ys)


def _cells_along(length: float, cell: float, name: str, notes: list[str]) -> int:
    n = max(1, int(math.floor(length / cell + 0.5)))  # nearest, halves up
    if not math.isclose(n * cell, length, rel_tol=1e-9, abs_tol=1e-6):
        notes.append(
            f"area.{name} = {length:g} m is not a multiple of the cell size {cell:g} m: "
            f"using {n} cells ({n * cell:g} m), centred on the same point"
        )
    return n


def _polygon_lonlat(area: Area, base_dir: Path, source: str) -> tuple[Polygon, str]:
    """The area polygon in WGS84 and the field it came from."""
    if area.polygon is not None:
        rings, fld = [list(area.polygon)], "area.polygon"
    else:
        fld = "area.geojson"
        path = Path(base_dir) / area.geojson
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"{path}: field 'area.geojson': file not found") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"{path}: field 'area.geojson': not a readable GeoJSON file ({exc})") from None
        source = str(path)
        crs_name = str(((doc.get("crs") or {}).get("properties") or {}).get("name", "")) if isinstance(doc, dict) else ""
        if crs_name and not any(k in crs_name.upper() for k in ("CRS84", "4326")):
            raise InputError(f"{path}: field 'area.geojson': coordinates must be WGS84 lon/lat, file says crs {crs_name!r}")
        geom = doc
        if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
            feats = doc.get("features") or []
            if len(feats) != 1:
                raise InputError(f"{path}: field 'area.geojson': the FeatureCollection must hold exactly one polygon feature, it has {len(feats)}")
            geom = feats[0]
        if isinstance(geom, dict) and geom.get("type") == "Feature":
            geom = geom.get("geometry") or {}
        if isinstance(geom, dict) and geom.get("type") == "MultiPolygon" and len(geom.get("coordinates", [])) == 1:
            geom = {"type": "Polygon", "coordinates": geom["coordinates"][0]}
        if not isinstance(geom, dict) or geom.get("type") != "Polygon":
            got = geom.get("type") if isinstance(geom, dict) else type(geom).__name__
            raise InputError(f"{path}: field 'area.geojson': expected a Polygon (or a Feature / FeatureCollection of one), got {got}")
        rings = geom.get("coordinates") or []
        if not rings or len(rings[0]) < 4:
            raise InputError(f"{path}: field 'area.geojson': the polygon has no outer ring of at least 3 vertices")
    try:
        coords = [np.asarray(r, dtype=float)[:, :2] for r in rings]
    except (ValueError, IndexError):
        raise InputError(f"{source}: field '{fld}': vertices must be [lon, lat] number pairs") from None
    for c in coords:
        if np.any(np.abs(c[:, 0]) > 180) or np.any(np.abs(c[:, 1]) > 90):
            raise InputError(f"{source}: field '{fld}': a vertex is not a [lon, lat] pair in degrees (|lon| <= 180, |lat| <= 90)")
    poly = Polygon(coords[0], coords[1:])
    if not poly.is_valid:
        raise InputError(f"{source}: field '{fld}': the polygon is not valid ({explain_validity(poly)}); "
                         "it must not cross itself")
    if poly.area == 0:
        raise InputError(f"{source}: field '{fld}': the polygon has zero area")
    return poly, fld


MAX_CELLS = 4_000_000  # as sarplan.grid.MAX_CELLS: beyond this the arc tables outgrow memory


def make_frame(area: Area, cell_size_m: float, base_dir: Path, source: str = "mission file") -> Frame:
    """Resolve the planning CRS and the grid geometry of ``area``."""
    if not cell_size_m > 0:
        raise InputError(f"{source}: field 'area.cell_size_m': must be > 0, got {cell_size_m}")
    notes: list[str] = []
    if area.polygon is None and area.geojson is None:
        rows = _cells_along(area.height_m, cell_size_m, "height_m", notes)
        cols = _cells_along(area.width_m, cell_size_m, "width_m", notes)
        if area.centre is None:
            return Frame(rows, cols, cell_size_m, notes=notes)
        lon, lat = area.centre.lon, area.centre.lat
        crs = planning_crs(area.crs, lon, lat, source)
        cs = crs_string(crs)
        cx, cy = transformer(WGS84, cs).transform(lon, lat)
        if not (math.isfinite(cx) and math.isfinite(cy)):
            raise InputError(f"{source}: field 'area.centre': ({lat}, {lon}) cannot be projected to {cs}")
        origin = (cx - cols * cell_size_m / 2.0, cy - rows * cell_size_m / 2.0)
        return Frame(rows, cols, cell_size_m, origin, cs, None, notes)

    poly_ll, fld = _polygon_lonlat(area, base_dir, source)
    minx, miny, maxx, maxy = poly_ll.bounds
    crs: CRS = planning_crs(area.crs, (minx + maxx) / 2.0, (miny + maxy) / 2.0, source)
    cs = crs_string(crs)
    tr = transformer(WGS84, cs)
    poly = shapely.transform(poly_ll, lambda xy: np.column_stack(tr.transform(xy[:, 0], xy[:, 1])))
    if not np.all(np.isfinite(shapely.get_coordinates(poly))):
        raise InputError(f"{source}: field '{fld}': the polygon cannot be projected to {cs}")
    if not poly.is_valid:  # projection can fold a polygon far outside the CRS's zone
        raise InputError(f"{source}: field '{fld}': the polygon is not valid in {cs} ({explain_validity(poly)})")
    x0, y0, x1, y1 = poly.bounds
    rows = max(1, math.ceil((y1 - y0) / cell_size_m - 1e-9))
    cols = max(1, math.ceil((x1 - x0) / cell_size_m - 1e-9))
    if rows * cols > MAX_CELLS:
        raise InputError(f"{source}: field '{fld}': the polygon needs {rows} x {cols} cells of {cell_size_m:g} m, "
                         f"more than sarplan plans ({MAX_CELLS:,}); use larger cells or a smaller area")
    notes.append(f"{fld}: grid covers the polygon's bounding box ({x1 - x0:.1f} m x {y1 - y0:.1f} m) "
                 f"with {rows} x {cols} cells; cells whose centre is outside are blocked as 'outside'")
    return Frame(rows, cols, cell_size_m, (x0, y0), cs, poly, notes)
