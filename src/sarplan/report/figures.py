"""Pictures of a plan: the robots' paths over the grid, and coverage over time.

``plan_figure`` draws the chosen plan into one PNG (``plan.png`` in the output folder):
left, the grid with cells shaded by the epoch they are explored (blocked cells dark
grey, elevation contours where there is terrain) and each robot's path; right, the
explored share per epoch against ERR and TRT.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _shade_unreachable(ax, result, chosen, extent) -> None:
    """Shade the explorable cells no robot of the fleet can reach (they stay unexplored)."""
    from matplotlib.patches import Patch

    from sarplan.problem import reachable_cells

    grid = result.grid
    cut_off = (grid.explorable & ~reachable_cells(result.mission, grid, chosen.problem.costs)).reshape(grid.rows, grid.cols)
    if not cut_off.any():
        return
    ax.imshow(np.where(cut_off, 1.0, np.nan), origin="lower", extent=extent, cmap="Reds", vmin=0, vmax=2.5, alpha=0.6)
    ax.add_artist(ax.legend(handles=[Patch(facecolor="#f4a582", label="explorable, cannot be reached"),
                                     Patch(facecolor="#4d4d4d", label="blocked")],
                            fontsize=7, loc="lower right", framealpha=0.8))


def plan_figure(result, path: Path) -> Path | None:
    """Write the plan's picture to ``path`` (PNG, atomically); None when there is no plan."""
    chosen = result.chosen
    if chosen is None or chosen.outcome.plan is None:
        return None
    plan, grid, spec = chosen.outcome.plan, result.grid, result.mission.spec
    size = grid.cell_size_m
    extent = (0, grid.cols * size, 0, grid.rows * size)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.4), gridspec_kw={"width_ratios": [1.1, 1]})

    when = plan.explored_epoch.reshape(grid.rows, grid.cols).astype(float)
    when[when < 0] = np.nan
    if result.mission.continuous:
        when *= result.mission.step_s
    im = ax.imshow(when, origin="lower", extent=extent, cmap="viridis", alpha=0.85)
    fig.colorbar(im, ax=ax, label="time explored (s)" if result.mission.continuous else "epoch explored", shrink=0.8)
    if grid.blocked.any():
        ax.imshow(np.where(grid.blocked, 1.0, np.nan), origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.3)
    _shade_unreachable(ax, result, chosen, extent)
    if np.ptp(grid.elevation_m) > 0:
        xs = (np.arange(grid.cols) + 0.5) * size
        ys = (np.arange(grid.rows) + 0.5) * size
        cs = ax.contour(xs, ys, grid.elevation_m, colors="white", linewidths=0.6, alpha=0.8)
        ax.clabel(cs, fontsize=6, fmt="%.0f m")
    centres = grid.centres_xy()
    colours = plt.cm.tab10(np.arange(len(plan.routes)) % 10)
    for route, colour in zip(plan.routes, colours):
        cells = [route.legs[0].src] + [leg.dst for leg in route.legs] if route.legs else []
        if not cells:
            continue
        xy = centres[cells]
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.6, label=route.robot_id)
        ax.plot(*xy[0], "o", color=colour, ms=6)
        ax.plot(*xy[-1], "s", color=colour, ms=5)
    ax.set_xlabel("x (m, from the south-west corner)")
    ax.set_ylabel("y (m)")
    kind = "" if result.feasible else ("best effort, ERR beyond TRT: " if chosen is result.best_effort
                                       else "best effort, most cells by TRT: ")
    step = result.mission.step_s
    when = f"{plan.mission_epochs * step:.0f} s" if result.mission.continuous else f"{plan.mission_epochs} epochs"
    ax.set_title(f"{spec.name}: {kind}{plan.fleet_size} robots, {when}", fontsize=10)
    if len(plan.routes) <= 10:
        ax.legend(fontsize=7, loc="upper right", framealpha=0.8)

    t = np.arange(plan.coverage.size) * step
    bx.step(t, 100 * plan.coverage / max(plan.n_explorable, 1), where="post", label="explored")
    bx.axhline(100 * spec.err, color="tab:red", ls="--", lw=1, label=f"ERR {100 * spec.err:g} %")
    trt_s = result.mission.trt_epochs * step
    bx.axvline(trt_s, color="tab:grey", ls=":", lw=1, label=f"TRT {trt_s:g} s")
    bx.set_xlabel("time (s)")
    bx.set_ylabel("explored (% of explorable cells)")
    bx.set_ylim(0, 100)
    bx.grid(alpha=0.3)
    bx.legend(loc="lower right", fontsize=8)
    lb, cells = chosen.outcome.lower_bound_epochs, result.coverage_bound_cells
    if chosen is result.max_coverage and cells is not None:
        bound = f"no plan explores more than {cells} cells by TRT"
    else:
        bound = "no bound" if lb is None else f"bound {lb * step:.0f} s" if result.mission.continuous \
            else f"bound {lb} epochs"
    bx.set_title(f"status {chosen.outcome.status.value}, {bound}")
    if grid.crs is not None:
        fig.text(0.01, 0.01, "Terrain and obstacles: see data/README.md for attribution "
                 "(© OpenStreetMap contributors; DEM producers).", fontsize=6, color="grey")
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp.png")  # mode from the umask, not 0600
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        Path(tmp).unlink(missing_ok=True)
    return path
