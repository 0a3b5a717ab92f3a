"""``report.html``: one self-contained page per run (no network: every script, style and picture inline).

Order: the summary and the answer; the map (an SVG drawn by the inline script from the
embedded JSON: hillshade as an inline PNG, blocked cells, explored cells and the robots'
paths up to the time of the slider, which grows the coverage); the coverage and per-robot
curves (the run's SVG plots, inline); the table of fleet sizes tried; the assumptions and
conventions (timing, planning step, reporting step, cell size, what ERR is a share of).
Elements a test or a reader looks up carry ids: ``answer``, ``fleet-size``, ``mission-time``,
``explored-final``, ``time`` (the slider), ``time-label``, ``coverage-label`` (with
``data-cells``), ``fleet-table``, ``conventions``.
"""

from __future__ import annotations

import base64
import html
import io
import json

MAX_SLIDER_STEPS = 2000  # slider positions at most (every n-th planning step beyond)

STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1000px;padding:1em 1.5em;color:#222}
h1{font-size:1.5em;margin-bottom:.2em} h2{font-size:1.15em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
.answer{font-size:1.1em;padding:.7em 1em;border-radius:6px;background:#e8f5e9;border-left:6px solid #2e7d32}
.answer.no{background:#fff3e0;border-left-color:#ef6c00}
dl.kv{display:grid;grid-template-columns:max-content auto;gap:.2em 1.2em;margin:.8em 0} dl.kv dt{color:#555} dl.kv dd{margin:0;font-weight:600}
table{border-collapse:collapse;font-size:.9em} td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right} th{background:#f3f3f3}
td.l,th.l{text-align:left} #map{width:100%;max-width:720px;height:auto;border:1px solid #999;background:#eee}
.slider{display:flex;align-items:center;gap:1em;margin:.5em 0} .slider input{flex:1;max-width:520px}
.legend span{display:inline-block;margin-right:1em;font-size:.85em} .legend i{display:inline-block;width:1em;height:.6em;margin-right:.3em}
img.plot{max-width:100%;height:auto} ul.notes li{font-size:.9em;color:#444} .small{font-size:.85em;color:#555}
"""

SCRIPT = """
(function(){
const D = JSON.parse(document.getElementById('data').textContent);
const NS = 'http://www.w3.org/2000/svg';
const svg = document.getElementById('map');
const W = D.grid.cols * D.grid.cell, H = D.grid.rows * D.grid.cell;
svg.setAttribute('viewBox', '0 0 ' + W + ' ' + H);
function el(name, attrs, parent){const e = document.createElementNS(NS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]); (parent || svg).appendChild(e); return e;}
const flip = el('g', {transform: 'translate(0,' + H + ') scale(1,-1)'});
if (D.hillshade) { const img = el('image', {href: D.hillshade, x: 0, y: 0, width: W, height: H,
  preserveAspectRatio: 'none', transform: 'translate(0,' + H + ') scale(1,-1)'}, flip); }
const cellLayer = el('g', {}, flip);
const cells = [];
for (let i = 0; i < D.grid.rows * D.grid.cols; i++) {
  const r = Math.floor(i / D.grid.cols), c = i % D.grid.cols;
  if (D.grid.blocked[i]) { el('rect', {x: c * D.grid.cell, y: r * D.grid.cell, width: D.grid.cell,
    height: D.grid.cell, fill: '#5b3a29', 'fill-opacity': 0.85}, cellLayer); continue; }
  if (D.explored_step[i] < 0) continue;
  cells.push([D.explored_step[i], el('rect', {x: c * D.grid.cell, y: r * D.grid.cell, width: D.grid.cell,
    height: D.grid.cell, fill: '#43a047', 'fill-opacity': 0.45, visibility: 'hidden'}, cellLayer)]);
}
const lw = Math.max(W, H) / 250;
const ZONE_STROKE = {1: '#7b1fa2', 2: '#ef6c00'};  // explored from its edge; passable only to some robot types
D.zones.forEach(function(z, i){ if (!z) return; const r = Math.floor(i / D.grid.cols), c = i % D.grid.cols;
  el('rect', {x: c * D.grid.cell, y: r * D.grid.cell, width: D.grid.cell, height: D.grid.cell, fill: 'none',
    stroke: ZONE_STROKE[z], 'stroke-width': lw / 2, 'stroke-dasharray': lw + ',' + lw, 'class': 'zone-' + z}, flip); });
const robots = D.robots.map(function(rb){
  const line = el('polyline', {fill: 'none', stroke: rb.colour, 'stroke-width': lw, 'stroke-linejoin': 'round'}, flip);
  const dot = el('circle', {r: lw * 2.2, fill: rb.colour, stroke: '#000', 'stroke-width': lw / 3}, flip);
  return {rb: rb, line: line, dot: dot};
});
for (const s of D.starts) el('path', {d: 'M' + s[0] + ',' + (s[1] + lw * 4) + ' l' + (lw * 3) + ',' + (-lw * 6) +
  ' l' + (-lw * 6) + ',0 z', fill: 'gold', stroke: '#000', 'stroke-width': lw / 3}, flip);
el('rect', {x: D.base[0] - lw * 2, y: D.base[1] - lw * 2, width: lw * 4, height: lw * 4, fill: 'red',
  stroke: '#000', 'stroke-width': lw / 3}, flip);
function at(rb, t){  // position and the points passed at time t (linear between waypoints)
  const T = rb.t; let k = 0; while (k + 1 < T.length && T[k + 1] <= t) k++;
  const pts = []; for (let j = 0; j <= k; j++) pts.push([rb.x[j], rb.y[j]]);
  if (k + 1 < T.length) { const f = (t - T[k]) / (T[k + 1] - T[k]);
    pts.push([rb.x[k] + f * (rb.x[k + 1] - rb.x[k]), rb.y[k] + f * (rb.y[k + 1] - rb.y[k])]); }
  return pts;
}
const slider = document.getElementById('time'), tl = document.getElementById('time-label'),
      cl = document.getElementById('coverage-label');
function show(){
  const step = Math.min(Number(slider.value) * D.slider_every, D.end_steps), t = step * D.step_s;
  for (const c of cells) c[1].setAttribute('visibility', c[0] <= step ? 'visible' : 'hidden');
  for (const r of robots) { const p = at(r.rb, t); r.line.setAttribute('points', p.map(q => q.join(',')).join(' '));
    const e = p[p.length - 1]; r.dot.setAttribute('cx', e[0]); r.dot.setAttribute('cy', e[1]); }
  const k = Math.min(step, D.mission_steps), n = D.coverage[k];  // after the mission end: the way home
  tl.textContent = 't = ' + t.toFixed(1) + ' s';
  cl.dataset.cells = n; cl.dataset.step = k;
  cl.textContent = 'explored ' + n + ' of ' + D.basis_cells + ' cells (' + (100 * n / D.basis_cells).toFixed(1) + ' %)';
}
slider.addEventListener('input', show); show();
})();
"""


def _zone_legend(grid) -> str:
    kinds = {1 if z.from_edge else 2 for z in grid.zones if not z.no_go}
    names = {1: ("#7b1fa2", "explored from its edge"), 2: ("#ef6c00", "passable only to some robot types")}
    return "".join(f'<span><i style="border:2px dashed {names[k][0]};background:none"></i>{names[k][1]}</span>'
                   for k in sorted(kinds))


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _data_uri(path, mime: str) -> str:
    with open(path, "rb") as fh:
        return f"data:{mime};base64," + base64.b64encode(fh.read()).decode("ascii")


def _hillshade_uri(grid) -> str | None:
    """The map plot's hillshade as an inline PNG, None where the ground is flat."""
    import matplotlib.pyplot as plt

    from sarplan.report.plots import SHADE_RANGE, hillshade

    shade = hillshade(grid)
    if shade is None:
        return None
    buf = io.BytesIO()
    plt.imsave(buf, shade[::-1], cmap="gray", vmin=SHADE_RANGE[0], vmax=SHADE_RANGE[1], format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _data(view) -> dict:
    from sarplan.report.plots import colours

    grid, plan = view.grid, view.plan
    x0, y0 = grid.origin_xy
    rgb = colours(len(view.samples.robots))
    steps = plan.end  # the slider runs to the last robot's return (return plans), else the mission end
    return {
        "grid": {"rows": grid.rows, "cols": grid.cols, "cell": grid.cell_size_m,
                 "blocked": grid.blocked.reshape(-1).astype(int).tolist()},
        "explored_step": plan.explored_epoch.tolist(),
        "coverage": plan.coverage.tolist(),
        "basis_cells": max(plan.n_explorable, 1),
        "mission_steps": plan.mission_epochs,
        "end_steps": steps,
        "step_s": view.step_s,
        "slider_every": max(1, -(-steps // MAX_SLIDER_STEPS)),
        "robots": [{"id": rs.robot_id, "colour": "#%02x%02x%02x" % tuple(int(255 * v) for v in c[:3]),
                    "t": rs.time_s.tolist(), "x": (rs.x_m - x0).round(3).tolist(), "y": (rs.y_m - y0).round(3).tolist()}
                   for rs, c in zip(view.samples.robots, rgb)],
        "starts": [list(p) for p in dict.fromkeys(view.start_xy)],
        "base": list(view.base_xy),
        "hillshade": _hillshade_uri(grid),
        "zones": _zone_codes(grid),
    }


def _zone_codes(grid) -> list[int]:
    """Per cell: 1 in an area explored from its edge, 2 passable only to some robot types, else 0 (no-go
    zones block their cells, drawn as blocked)."""
    import numpy as np

    code = np.zeros(grid.n_cells, dtype=int)
    for z in grid.zones:
        if not z.no_go:
            code[(z.cells.reshape(-1) & ~grid.blocked.reshape(-1)) & (code == 0)] = 1 if z.from_edge else 2
    return code.tolist()


def _answer(s: dict) -> str:
    if s["feasible"]:
        more = "" if s["minimal_fleet_proven"] else " (fewer robots not proven impossible)"
        return (f'<p class="answer" id="answer">Send <b id="fleet-size">{s["fleet_size"]}</b> robot(s) '
                f'({_e(", ".join(s["robots"]))}): they explore <b id="explored-final">'
                f'{100 * s["explored_fraction"]:.1f} %</b> (ERR {100 * s["err_fraction"]:g} %) in '
                f'<b id="mission-time">{s["mission_time_s"]:.1f} s</b>, within the TRT of {s["trt_s"]:g} s; '
                f'status {_e(s["status"])}{_e(more)}.</p>')
    be = s.get("best_effort") or s.get("max_coverage") or {}
    shown = (f' Shown: the best effort with <b id="fleet-size">{be.get("fleet_size")}</b> robots, '
             f'<b id="explored-final">{100 * (be.get("explored_fraction") or 0):.1f} %</b> explored in '
             f'<b id="mission-time">{(be.get("mission_time_s") or 0):.1f} s</b>.') if be.get("fleet_size") else ""
    return (f'<p class="answer no" id="answer">No fleet of at most {s["tfs"]} robots meets ERR '
            f'{100 * s["err_fraction"]:g} % within the TRT of {s["trt_s"]:g} s ({_e(s["verdict"])}): '
            f'{_e(s["reason"])}.{shown}</p>')


def _fleet_table(s: dict) -> str:
    head = ("robots", "status", "meets TRT", "mission time (s)", "explored", "bound (s)", "gap (s)",
            "energy per robot (kJ)", "solve (s)", "method")
    rows = []
    for e in s["per_fleet_size"]:
        energy = ", ".join(f"{x / 1000:.1f}" for x in e["energy_J"]) if e["energy_J"] else "-"
        cells = [e["fleet_size"], e["status"], "yes" if e["meets_trt"] else "no",
                 "-" if e["mission_time_s"] is None else f"{e['mission_time_s']:.1f}",
                 "-" if e["explored_fraction"] is None else f"{100 * e['explored_fraction']:.1f} %",
                 "-" if e["lower_bound_s"] is None else f"{e['lower_bound_s']:.1f}",
                 "-" if e["gap_s"] is None else f"{e['gap_s']:.1f}", energy, f"{e['solve_time_s']:.2f}", e["method"]]
        rows.append("<tr>" + "".join(f'<td{" class=l" if k in (1, 9) else ""}>{_e(c)}</td>'
                                     for k, c in enumerate(cells)) + "</tr>")
    ths = "".join(f'<th{" class=l" if k in (1, 9) else ""}>{h}</th>' for k, h in enumerate(head))
    return f'<table id="fleet-table"><thead><tr>{ths}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def _conventions(view) -> str:
    s, g = view.summary, view.summary["grid"]
    c = s["conventions"]
    basis = ("the explorable cells the fleet can reach from its starts" if c["err_of"] == "reachable"
             else "every explorable (not blocked) cell, reachable or not")
    timing = ("continuous: every move takes its real travel time, rounded up to the planning step"
              if s["timing"] == "continuous" else "epochs (the paper's model): every move a whole number of epochs")
    items = [
        ("timing", timing),
        ("planning step (step_s)", f"{s['step_s']:.6g} s: every time is planning steps x step_s"),
        ("reporting step (epoch_s)", f"{s['epoch_s']:g} s (rows of coverage.csv)"),
        ("cell size", f"{g['cell_size_m']:g} m; grid {g['rows']} x {g['cols']}, {g['explorable_cells']} explorable, "
                      f"{g['blocked_cells']} blocked, {g['reachable_cells']} reachable"),
        ("ERR basis", f"ERR {100 * s['err_fraction']:g} % = {g['required_cells']} cells, a share of {basis} "
                      f"(conventions.err_of: {c['err_of']}); blocked cells are not part of the area"),
        ("start cells", "count as explored at t = 0" if c["start_explored"] else
         "not explored at t = 0 (a robot senses its start cell like any other)"),
        ("moves", c["moves"] or "real travel time (continuous timing)"),
        ("planning CRS", g["crs"] or "none: an abstract area (local metres from the south-west corner)"),
        ("times shown", "seconds from the mission start"),
    ]
    dl = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items)
    notes = "".join(f"<li>{_e(n)}</li>" for n in view.notes)
    return f'<dl class="kv" id="conventions">{dl}</dl>' + (f'<ul class="notes">{notes}</ul>' if notes else "")


def report_html(view, plots_dir) -> str:
    """The page of a run with a plan; ``plots_dir`` holds its coverage.svg and robot_curves.svg."""
    s = view.summary
    data = json.dumps(_data(view), allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    legend = "".join(f'<span><i style="background:{r["colour"]}"></i>{_e(r["id"])}</span>'
                     for r in _data_robots_legend(view))
    last = -(-view.plan.end // max(1, -(-view.plan.end // MAX_SLIDER_STEPS)))
    plots = "".join(f'<p><img class="plot" alt="{_e(alt)}" src="{_data_uri(plots_dir / name, "image/svg+xml")}"></p>'
                    for name, alt in (("coverage.svg", "explored area over time"),
                                      ("robot_curves.svg", "per robot speed, elevation, energy and battery")))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width,initial-scale=1">
<title>sarplan report: {_e(view.name)}</title><style>{STYLE}</style></head>
<body>
<h1>{_e(view.name)}</h1>
<p class="small">sarplan mission plan report: every time is in seconds from the mission start.</p>
{_answer(s)}
<h2>Map</h2>
<div class="slider"><label for="time">time</label><input type="range" id="time" min="0" max="{last}" value="{last}">
<span id="time-label"></span> <b id="coverage-label"></b></div>
<svg id="map" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="map of the paths"></svg>
<p class="legend">{legend}<span><i style="background:#43a047;opacity:.5"></i>explored by then</span>
<span><i style="background:#5b3a29"></i>blocked</span><span><i style="background:gold"></i>start</span>
<span><i style="background:red"></i>base station</span>{_zone_legend(view.grid)}</p>
<p class="small">North is up (grid north of the planning CRS); the map is {s['grid']['cols'] * s['grid']['cell_size_m']:g} m
wide.</p>
<h2>Curves</h2>
{plots}
<h2>Fleet sizes tried</h2>
{_fleet_table(s)}
<h2>Assumptions and conventions</h2>
{_conventions(view)}
<script type="application/json" id="data">{data}</script>
<script>{SCRIPT}</script>
</body></html>
"""


def _data_robots_legend(view) -> list[dict]:
    from sarplan.report.plots import colours

    return [{"id": rs.robot_id, "colour": "#%02x%02x%02x" % tuple(int(255 * v) for v in c[:3])}
            for rs, c in zip(view.samples.robots, colours(len(view.samples.robots)))]


def write_report(view, folder, progress=None) -> list[str]:
    """Plots, report.html and the exports of a run with a plan into ``folder``; the names written.

    ``progress(label)`` is called before each part (for a progress display)."""
    from pathlib import Path

    from sarplan.export import MISSION_T0, export_texts
    from sarplan.report.plots import write_plots

    folder = Path(folder)
    if view.samples is None:
        return []
    tick = progress or (lambda label: None)
    tick("plots")
    names = write_plots(view, folder)
    tick("report.html")
    texts = {"report.html": report_html(view, folder)}
    tick("exports")
    texts.update(export_texts(view, view.start_time or MISSION_T0))
    for name, text in texts.items():
        (folder / name).parent.mkdir(exist_ok=True)
        with open(folder / name, "w", newline="", encoding="utf-8") as fh:
            fh.write(text)
    return names + list(texts)


def rerender(run_dir, mission_file, progress=None) -> list[str]:
    """Re-render plots, report.html and exports of the finished run in ``run_dir`` (its
    plan.json) for the mission in ``mission_file``; the names written. Bad input (no
    plan.json, a damaged one, another mission's) raises ``InputError`` naming file and field.

    The files are written into a staging folder in ``run_dir`` and renamed into place."""
    import os
    import shutil
    import tempfile
    from pathlib import Path

    from sarplan.errors import InputError
    from sarplan.grid import build_grid
    from sarplan.io import read_text_file
    from sarplan.mission import load_mission
    from sarplan.problem import build_problem, fleet_costs
    from sarplan.report import STAGING_PREFIX
    from sarplan.report.document import read_plan_document
    from sarplan.report.samples import document_view
    from sarplan.validate.document import problem_fingerprint

    run_dir = Path(run_dir)
    plan_file = run_dir / "plan.json"
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a folder (give the --out folder of a 'sarplan plan' run)")
    if not plan_file.is_file():
        raise InputError(f"{plan_file}: missing: {run_dir} is not the output folder of a 'sarplan plan' run")
    doc = read_plan_document(read_text_file(plan_file, "plan file"), str(plan_file))
    mission = load_mission(mission_file)
    if doc.mission.name != mission.spec.name:
        raise InputError(f"{plan_file}: field 'mission.name': the plan is for mission {doc.mission.name!r}, "
                         f"{mission_file} is {mission.spec.name!r}")
    grid, _ = build_grid(mission)
    full = build_problem(mission, mission.spec.tfs, grid, fleet_costs(mission, grid))
    if doc.mission.fingerprint != problem_fingerprint(full):
        raise InputError(f"{plan_file}: field 'mission.fingerprint': the plan was made for another version of "
                         f"{mission_file} (grid, obstacles, robots, profiles, ERR/TRT or conventions differ)")
    if doc.plan is None:
        raise InputError(f"{plan_file}: field 'plan': the run has no plan to report ({doc.summary.reason})")
    from sarplan.validate.document import check_plan_file

    rep, _, _ = check_plan_file(doc, mission, grid, full.costs, str(plan_file))
    if not rep.valid:  # a hand-edited route or claim: drawing it would show a plan that is not true
        raise InputError("\n".join(f"{plan_file}: invalid: {e}" for e in rep.errors[:10]))
    view = document_view(doc, mission, grid, full.basis_cells, full.costs)
    stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=run_dir))
    try:
        names = write_report(view, stage, progress)
        for name in names:
            (run_dir / name).parent.mkdir(exist_ok=True)
            os.replace(stage / name, run_dir / name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return names
