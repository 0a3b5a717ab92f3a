"""Plots of a run (matplotlib, PNG and SVG), all drawn from a ``RunView``.

- ``coverage``: explored share (% of the cells ERR is a share of) over time for every fleet
  size with a plan, ERR and TRT marked;
- ``map``: the paths on the map in the planning CRS: hillshade of the elevation where there
  is any, blocked cells, start and base station, one colour per robot, arrows along each
  path and numbered waypoints, a scale bar and a north arrow (grid north);
- ``robot_curves``: per robot speed, elevation, energy spent and battery (reserve marked)
  over time.

``write_plots(view, folder)`` writes every picture (``PLOT_FILES``) and returns their names.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib
import matplotlib.colors

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LightSource  # noqa: E402
from sarplan.types import BLOCK_ZONE  # noqa: E402

PLOTS = ("coverage", "map", "robot_curves")
FORMATS = ("png", "svg")
PLOT_FILES = tuple(f"{p}.{f}" for p in PLOTS for f in FORMATS)
DPI = 100
COVERAGE_SIZE_IN = (8.0, 4.5)  # 800 x 450 px
MAP_SIZE_IN = (8.0, 8.0)  # 800 x 800 px
MAP_LEGEND_BELOW = -0.085  # the map legend's top, in axes heights below the map (under the x label)
MAP_LEGEND_COLUMNS = 4  # at least; more when the rows would not fit
MAP_LEGEND_ROWS = 4  # at most: the room between the x label and the footnote
CURVES_WIDTH_IN, CURVES_PANEL_IN = 8.0, 2.2
CURVES_LEGEND_ROOM = 1.35  # the speed panel's height over the top speed: the robots' legend sits above the lines
MAX_LABELS = 12  # numbered waypoints per robot on the map (every n-th when there are more)
BLOCKED_COLOUR = "#5b3a29"  # buildings and other blocked cells
BLOCKED_CMAP = matplotlib.colors.ListedColormap([BLOCKED_COLOUR])
UNREACHABLE_COLOUR = "#d6604d"  # explorable cells no robot of the fleet can reach
UNREACHABLE_CMAP = matplotlib.colors.ListedColormap([UNREACHABLE_COLOUR], name="unreachable")
EXPLORED_CMAP = "viridis"  # cells tinted by the time they are explored
EXPLORED_ALPHA = 0.45
SVG_META = {"Date": None}  # reproducible SVGs: no creation date
SHADE_LIGHT = {"azdeg": 315, "altdeg": 45}  # the hillshade's light: from the north-west, 45 deg up
SHADE_RANGE = (-0.8, 1.1)  # hillshade values mapped to black .. white: a light grey ground


def colours(n: int) -> np.ndarray:
    """One colour per robot (tab10, then tab20)."""
    cmap = plt.cm.tab10 if n <= 10 else plt.cm.tab20
    return cmap(np.arange(n) % cmap.N)


def save_figure(fig, folder: Path, stem: str) -> list[str]:
    """Write ``fig`` as ``stem``.png and ``stem``.svg into ``folder`` and close it; the names."""
    names = []
    for fmt in FORMATS:
        fig.savefig(folder / f"{stem}.{fmt}", dpi=DPI, metadata=SVG_META if fmt == "svg" else None)
        names.append(f"{stem}.{fmt}")
    plt.close(fig)
    return names


def _bound_text(s: dict) -> str:
    """The shown plan's status and proven bound, in words."""
    mc = s.get("max_coverage") or {}
    if not s["feasible"] and mc.get("bound_cells") is not None and s.get("best_effort") is None:
        return f"status {s['status']}; no plan explores more than {mc['bound_cells']} cells by TRT"
    if s["lower_bound_s"] is None:
        return f"status {s['status']}; no proven bound"
    return f"status {s['status']}; proven bound {s['lower_bound_s']:.0f} s"


def _label(k: int) -> str:
    return f"{k} robot{'s' if k > 1 else ''}"


def _other_sizes(view, ax) -> str:
    """Mark the fleet sizes tried whose curve is not drawn; the footnote saying what is shown."""
    drawn = {c.fleet_size for c in view.curves}
    ends = [e for e in view.summary["per_fleet_size"] if e["fleet_size"] not in drawn and e["mission_time_s"] is not None]
    none = [e for e in view.summary["per_fleet_size"] if e["mission_time_s"] is None and e["fleet_size"] not in drawn]
    for e in ends:
        ax.plot(e["mission_time_s"], 100 * e["explored_fraction"], "o", ms=7, mfc="white", mec="grey", zorder=4,
                label=f"{_label(e['fleet_size'])}: end only")
    efforts = [c for c in view.curves if c.kind]
    notes = ["lines: " + ("every fleet size tried that has a plan" if not ends else "the plans plan.json holds")
             + (" and the best effort" if efforts and not ends else "")]
    if ends:
        notes.append("circles: where the plans of " + ", ".join(_label(e["fleet_size"]) for e in ends)
                     + " end (their curves are not stored in plan.json)")
    if none:
        notes.append("no plan with " + ", ".join(f"{_label(e['fleet_size'])} ({e['status']})" for e in none))
    return "; ".join(notes)


def coverage_figure(view):
    """Explored share over time, one line per fleet size with a plan; ERR and TRT marked; the
    fleet sizes tried without a drawn curve marked or named."""
    s = view.summary
    fig, ax = plt.subplots(figsize=COVERAGE_SIZE_IN)
    for c in sorted(view.curves, key=lambda c: c.fleet_size):
        ax.step(c.time_s, c.percent, where="post", lw=2.2 if c.chosen else 1.2, zorder=3 if c.chosen else 2,
                label=_label(c.fleet_size) + (f", {c.kind}" if c.kind else "") + (" (shown plan)" if c.chosen else ""))
    footnote = _other_sizes(view, ax)
    ax.axhline(100 * s["err_fraction"], color="tab:red", ls="--", lw=1, label=f"ERR {100 * s['err_fraction']:g} %")
    ax.axvline(s["trt_s"], color="black", ls=":", lw=1, label=f"TRT {s['trt_s']:g} s")
    ends = [float(c.time_s[-1]) for c in view.curves] + [e["mission_time_s"] or 0.0 for e in s["per_fleet_size"]]
    ax.set_xlim(0, max([s["trt_s"]] + ends) * 1.03)
    ax.set_ylim(0, 100)
    ax.set_xlabel("time from the mission start (s)")
    basis = "reachable" if s["conventions"]["err_of"] == "reachable" else "explorable"
    ax.set_ylabel(f"explored (% of {basis} cells)")
    ax.set_title(f"{view.name}: explored area over time\n{_bound_text(s)}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.text(0.01, 0.01, textwrap.fill(footnote, 150), fontsize=7, color="dimgrey", va="bottom")
    fig.tight_layout(rect=(0, 0.04 + 0.025 * (len(footnote) > 150), 1, 1))
    return fig


def _extent(grid) -> tuple[float, float, float, float]:
    x0, y0 = grid.origin_xy
    return (x0, x0 + grid.cols * grid.cell_size_m, y0, y0 + grid.rows * grid.cell_size_m)


def shown_elevation(grid) -> np.ndarray:
    """The elevation the map shows (m): the fine DEM sample where there is one, else one value per cell."""
    return grid.elevation_fine_m if grid.elevation_fine_m is not None else grid.elevation_m


def hillshade(grid) -> np.ndarray | None:
    """Hillshade of ``shown_elevation`` (rows south first, as the grid's), None where the ground is flat;
    drawn in grey over ``SHADE_RANGE`` by the map plot and report.html."""
    elev = shown_elevation(grid)
    if np.ptp(elev) <= 0:
        return None
    spacing = grid.cell_size_m / (elev.shape[0] / grid.rows)
    return LightSource(**SHADE_LIGHT).hillshade(elev, vert_exag=1.0, dx=spacing, dy=spacing)


def _background(ax, grid) -> None:
    """Hillshade of the elevation (where it varies), blocked cells dark grey."""
    ext = _extent(grid)
    shade = hillshade(grid)
    if shade is not None:
        elev = shown_elevation(grid)
        ax.imshow(shade, origin="lower", extent=ext, cmap="gray", vmin=SHADE_RANGE[0], vmax=SHADE_RANGE[1],
                  interpolation="bilinear")
        xs = np.linspace(ext[0], ext[1], elev.shape[1])
        ys = np.linspace(ext[2], ext[3], elev.shape[0])
        cs = ax.contour(xs, ys, elev, colors="sienna", linewidths=0.5, alpha=0.7)
        ax.clabel(cs, fontsize=6, fmt="%.0f m")
    else:
        ax.imshow(np.ones((1, 1)), extent=ext, cmap="gray", vmin=0, vmax=1.1)
    if grid.blocked.any():
        ax.imshow(np.where(grid.blocked, 1.0, np.nan), origin="lower", extent=ext, cmap=BLOCKED_CMAP, vmin=0, vmax=1,
                  interpolation="nearest", alpha=0.9, zorder=2)


def _explored(ax, view):
    """Cells tinted by the time the shown plan explores them; unreachable cells in red. The image."""
    grid, ext = view.grid, _extent(view.grid)
    when = view.plan.explored_epoch.reshape(grid.rows, grid.cols).astype(float) * view.step_s
    when[view.plan.explored_epoch.reshape(grid.rows, grid.cols) < 0] = np.nan
    im = ax.imshow(when, origin="lower", extent=ext, cmap=EXPLORED_CMAP, alpha=EXPLORED_ALPHA, interpolation="nearest",
                   zorder=1)
    if view.unreachable is not None and view.unreachable.any():
        ax.imshow(np.where(view.unreachable, 1.0, np.nan), origin="lower", extent=ext, cmap=UNREACHABLE_CMAP, vmin=0,
                  vmax=1, alpha=0.5, interpolation="nearest", zorder=1)
        ax.plot([], [], "s", color=UNREACHABLE_COLOUR, alpha=0.6, ms=8, label="cannot be reached")
    return im


def _path(ax, rs, colour) -> None:
    """A robot's path: a line, an arrow on every move, every n-th waypoint numbered."""
    ax.plot(rs.x_m, rs.y_m, "-", color=colour, lw=1.6, alpha=0.9, label=rs.robot_id)
    moved = np.flatnonzero((np.diff(rs.x_m) != 0) | (np.diff(rs.y_m) != 0))
    if moved.size:
        mx = (rs.x_m[moved] + rs.x_m[moved + 1]) / 2
        my = (rs.y_m[moved] + rs.y_m[moved + 1]) / 2
        ax.quiver(mx, my, np.cos(rs.heading_rad[moved + 1]), np.sin(rs.heading_rad[moved + 1]), color=colour,
                  angles="xy", pivot="middle", scale=40, width=0.004, headwidth=4, headlength=4)
    places = np.concatenate(([0], moved + 1))
    every = max(1, int(np.ceil(places.size / MAX_LABELS)))
    for n, k in enumerate(places[::every]):
        ax.annotate(str(n * every), (rs.x_m[k], rs.y_m[k]), fontsize=6, color="white", ha="center", va="center",
                    bbox={"boxstyle": "circle,pad=0.15", "fc": colour, "ec": "none", "alpha": 0.9})


def _scale_bar(ax, grid) -> None:
    x0, x1, y0, y1 = _extent(grid)
    width = x1 - x0
    raw = width / 4
    bar = 10 ** np.floor(np.log10(raw))
    bar = max(b for b in (bar, 2 * bar, 5 * bar) if b <= raw)
    bx, by = x1 - 0.05 * width - bar, y0 + 0.04 * (y1 - y0)
    ax.plot([bx, bx + bar], [by, by], color="black", lw=4, solid_capstyle="butt")
    ax.plot([bx, bx + bar], [by, by], color="white", lw=1.5, solid_capstyle="butt")
    ax.text(bx + bar / 2, by + 0.02 * (y1 - y0), f"{bar:g} m", ha="center", va="bottom", fontsize=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})


def _north_arrow(ax) -> None:
    ax.annotate("N", xy=(0.94, 0.95), xytext=(0.94, 0.83), xycoords="axes fraction", ha="center", va="center",
                fontsize=11, fontweight="bold", arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
                bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})


def _zones(ax, grid) -> None:
    """Zone outlines (docs/zones.md): no-go red and hatched, per-type zones orange and dashed."""
    import shapely

    x0, y0 = grid.origin_xy
    if grid.zones and grid.block_reason is not None and (grid.block_reason == BLOCK_ZONE).any():
        from matplotlib.colors import ListedColormap

        ax.imshow(np.where(grid.block_reason == BLOCK_ZONE, 1.0, np.nan), origin="lower", extent=_extent(grid),
                  cmap=ListedColormap(["#f6d0cc"]), vmin=0, vmax=1, interpolation="nearest", zorder=3)
        ax.plot([], [], "s", color="#f6d0cc", ms=8, label="cells a no-go zone closes")
    labelled = set()
    for z in grid.zones:
        kind = "no-go zone" if z.no_go else "zone passable to " + ", ".join(z.passable_to)
        colour, style = ("red", "-") if z.no_go else ("darkorange", "--")
        if z.from_edge:  # closed to all, explored from its edge
            kind, colour, style = "explored from its edge", "purple", ":"
        parts = [p for p in shapely.get_parts(shapely.from_wkb(z.geometry_wkb)) if p.geom_type == "Polygon"]
        for poly in parts:
            xy = np.asarray(poly.exterior.coords)
            ax.fill(xy[:, 0] + x0, xy[:, 1] + y0, fill=False, ec=colour, ls=style, lw=1.4,
                    hatch="///" if z.no_go else None, zorder=4, label=None if kind in labelled else kind)
            labelled.add(kind)
        if parts:
            c = max(parts, key=lambda p: p.area).representative_point()
            ax.annotate(z.name, (c.x + x0, c.y + y0), fontsize=6, color=colour, ha="center", zorder=6,
                        bbox={"fc": "white", "ec": "none", "alpha": 0.6, "pad": 0.5})


def _no_return_marks(ax, view, x0: float, y0: float) -> None:
    """Return plans: where each robot turns for home (its points of no return, docs/return.md)."""
    points = [c for r in (view.plan.routes if view.plan is not None else ()) for _, c, _ in r.no_return]
    if points:
        xy = view.grid.centres_xy()[points]
        ax.plot(xy[:, 0] + x0, xy[:, 1] + y0, "X", ms=9, mfc="white", mec="black", label="point of no return",
                zorder=6)


def _depot_marks(ax, view, x0: float, y0: float) -> None:
    """Return plans: the depots of ``return.to`` and how many battery swaps the plan makes (docs/return.md)."""
    swaps = view.plan.swaps if view.plan is not None else 0
    said = f": {swaps} battery swap(s) in all" if swaps else ""
    if view.depot_xy:
        xy = np.array(view.depot_xy)
        ax.plot(xy[:, 0] + x0, xy[:, 1] + y0, "s", ms=13, mfc="none", mec="black", mew=2, label="depot" + said,
                zorder=5)
    elif swaps:
        ax.plot([], [], " ", label=f"the base station is the depot{said}")


def map_figure(view):
    """The paths over the terrain in the planning CRS."""
    grid, s = view.grid, view.summary
    fig, ax = plt.subplots(figsize=MAP_SIZE_IN)
    _background(ax, grid)
    _zones(ax, grid)  # zones block (docs/zones.md)
    im = _explored(ax, view) if view.plan is not None else None
    if view.samples is not None:
        for rs, colour in zip(view.samples.robots, colours(len(view.samples.robots))):
            _path(ax, rs, colour)
    x0, y0 = grid.origin_xy
    ax.plot(view.base_xy[0] + x0, view.base_xy[1] + y0, "^", ms=20, mfc="none", mec="red", mew=2.5,
            label="base station", zorder=5)  # open, so a start in the same cell shows through
    starts = np.array(sorted(set(view.start_xy))) if view.start_xy else np.empty((0, 2))
    if starts.size:
        ax.plot(starts[:, 0] + x0, starts[:, 1] + y0, "*", ms=14, mfc="gold", mec="black", label="start", zorder=6)
    if grid.blocked.any():
        ax.plot([], [], "s", color=BLOCKED_COLOUR, ms=8, label="blocked")
    _depot_marks(ax, view, x0, y0)
    _no_return_marks(ax, view, x0, y0)
    ext = _extent(grid)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    crs = grid.crs or "local frame (abstract area)"
    ax.set_xlabel(f"x / easting (m), {crs}")
    ax.set_ylabel("y / northing (m)")
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.tick_params(labelsize=7)
    _scale_bar(ax, grid)
    _north_arrow(ax)
    if im is not None:
        fig.colorbar(im, ax=ax, shrink=0.7, pad=0.02, label="time the cell is explored (s)")
    # below the map, not on it: a legend inside the axes hid the paths and cells under it
    # (at most MAP_LEGEND_ROWS rows, so that a large fleet stays inside the picture: more columns, smaller text)
    n = len(ax.get_legend_handles_labels()[1])
    cols = max(MAP_LEGEND_COLUMNS, -(-n // MAP_LEGEND_ROWS))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, MAP_LEGEND_BELOW), ncol=cols,
              fontsize=7 if cols <= MAP_LEGEND_COLUMNS else 6 if cols <= MAP_LEGEND_COLUMNS + 1 else 5,
              frameon=False, markerscale=0.6)
    answer = _label(s["fleet_size"]) if s["feasible"] else "best effort (goal not met)"
    ax.set_title(f"{view.name}: {answer}\nnumbered markers: order of the places each robot visits", fontsize=10)
    if grid.crs is not None:
        fig.text(0.01, 0.005, "Terrain and obstacles: see data/README.md (© OpenStreetMap contributors; DEM "
                 "producers). North arrow: grid north of the planning CRS.", fontsize=6, color="grey")
    fig.tight_layout()
    return fig


def curves_figure(view):
    """Per robot: speed, elevation, energy spent and battery over time (reserve marked)."""
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(CURVES_WIDTH_IN, 4 * CURVES_PANEL_IN))
    robots = view.samples.robots if view.samples else ()
    for rs, colour in zip(robots, colours(len(robots))):
        axes[0].step(rs.time_s, rs.speed_mps, where="pre", color=colour, label=rs.robot_id)
        axes[1].plot(rs.time_s, rs.elevation_m, "-", color=colour)
        axes[2].plot(rs.time_s, rs.energy_J / 1000, "-", color=colour)
        info = view.robots.get(rs.robot_id)
        cap = info.capacity_J if info else float(rs.battery_J[0])
        axes[3].plot(rs.time_s, 100 * rs.battery_J / cap, "-", color=colour)
        if info and info.reserve_J > 0:
            axes[3].axhline(100 * info.reserve_J / cap, color=colour, ls="--", lw=0.8)
    if any(view.robots[rs.robot_id].reserve_J > 0 for rs in robots if rs.robot_id in view.robots):
        axes[3].plot([], [], "k--", lw=0.8, label="reserve")
        axes[3].legend(fontsize=7, loc="lower left")
    top = max((float(rs.speed_mps.max()) for rs in robots), default=0.0)
    axes[0].set_ylim(0, max(top, 0.1) * CURVES_LEGEND_ROOM)  # room above the lines for the legend
    for ax, label in zip(axes, ("speed (m/s)", "elevation (m)", "energy spent (kJ)", "battery (% of full)")):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[3].set_ylim(bottom=0)
    axes[3].set_xlabel("time from the mission start (s)")
    if robots:
        axes[0].legend(fontsize=7, loc="upper right", ncol=min(len(robots), 5))
    axes[0].set_title(f"{view.name}: per robot over time", fontsize=11)
    fig.tight_layout()
    return fig


def write_plots(view, folder: Path | str) -> list[str]:
    """Every plot of a run with a plan into ``folder`` (PNG and SVG); their names."""
    folder = Path(folder)
    if view.samples is None:
        return []
    names = []
    for stem, draw in (("coverage", coverage_figure), ("map", map_figure), ("robot_curves", curves_figure)):
        names += save_figure(draw(view), folder, stem)
    return names
