"""How quickly can one robot, alone on the terrain instance, explore its share of cells?

The bound prices every explored cell at its quickest entry. This asks what a walk can reach
when nothing else limits it: one robot, the whole map fresh, no battery, no other robot, free
to choose *which* ``L`` cells (``L`` = the cells each robot of the fleet must explore). Per
start it prints the time per explored cell, in quickest moves, of

* the greedy walk (quickest move into a fresh neighbour, then Warnsdorff's rule: the rule of
  ``walker.walk`` without regions, claims or batteries), and
* a beam search over walks into fresh neighbours (the ``--width`` quickest partial walks kept at
  every length; a walk with no fresh neighbour takes the quickest route to the nearest fresh cell),

against the quickest entries of the cells the beam's walk explores (what the bound charges).

    .venv/bin/python benchmarks/walk_alone.py --terrain 64 8 --starts 8 --width 400
"""

from __future__ import annotations

import argparse
import heapq
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from darp_compare import terrain_instance  # noqa: E402

from sarplan.solvers.bounds import _profile_prices  # noqa: E402
from sarplan.solvers.large.graph import adjacency_cache  # noqa: E402


def _route(out, here: int, fresh) -> tuple[int, int] | None:
    """(steps, cell) of the quickest route to the nearest fresh cell."""
    dist, heap = {here: 0}, [(0, here)]
    while heap:
        d0, u = heapq.heappop(heap)
        if d0 > dist[u]:
            continue
        if u != here and fresh(u):
            return d0, u
        for v, ep, _ in out[u]:
            if v != u and d0 + ep < dist.get(v, np.inf):
                dist[v] = d0 + ep
                heapq.heappush(heap, (d0 + ep, v))
    return None


def greedy(out, explorable, start: int, cells: int) -> int:
    """Steps of the greedy walk exploring ``cells`` cells from ``start``."""
    seen, here, steps = {start}, start, 0
    fresh = lambda c: explorable[c] and c not in seen  # noqa: E731
    for _ in range(cells):
        best = None
        for d, ep, _ in out[here]:
            if d != here and fresh(d):
                deg = sum(1 for d2, _, _ in out[d] if d2 not in (d, here) and fresh(d2))
                if best is None or (ep, deg) < best[0]:
                    best = ((ep, deg), d, ep)
        got = (best[2], best[1]) if best else _route(out, here, fresh)
        if got is None:
            break
        steps += got[0]
        here = got[1]
        seen.add(here)
    return steps


def beam(out, explorable, start: int, cells: int, width: int) -> tuple[int, list[int]]:
    """(steps, explored cells) of the quickest walk the beam search finds."""
    states = [(0, start, frozenset([start]), ())]
    for _ in range(cells):
        nxt: dict = {}
        for steps, here, seen, path in states:
            fresh = lambda c, seen=seen: explorable[c] and c not in seen  # noqa: E731
            moves = [(ep, d) for d, ep, _ in out[here] if d != here and fresh(d)]
            if not moves:
                got = _route(out, here, fresh)
                moves = [got] if got else []
            for ep, d in moves:
                key = (d, seen | {d})
                if key not in nxt or steps + ep < nxt[key][0]:
                    nxt[key] = (steps + ep, d, key[1], path + (d,))
        if not nxt:
            break
        states = heapq.nsmallest(width, nxt.values(), key=lambda s: s[0])
    best = states[0]
    return best[0], list(best[3])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrain", type=int, nargs=2, metavar=("N", "K"), default=(64, 8))
    ap.add_argument("--starts", type=int, default=8, help="robot starts tried (the first ones)")
    ap.add_argument("--width", type=int, default=400, help="beam width")
    args = ap.parse_args(argv)
    n, k = args.terrain
    p = terrain_instance(n, k)
    costs = p.costs[p.robots[0].profile]
    out = adjacency_cache(p)[p.robots[0].profile].out
    explorable = p.grid.explorable.ravel().tolist()
    quick = _profile_prices(p, costs)[1]
    q = costs.quickest_steps
    cells = int(np.ceil(p.required_cells / k))
    print(f"terrain {n}x{n}, {cells} cells a robot; time per explored cell in quickest moves ({q} steps)")
    print("| start | greedy | beam | the beam's cells' quickest entries | beam over entries |\n|---|---:|---:|---:|---:|")
    rows = []
    for r in p.robots[:args.starts]:
        g = greedy(out, explorable, r.start_cell, cells)
        b, walked = beam(out, explorable, r.start_cell, cells, args.width)
        if len(walked) < cells:  # a start the robot cannot leave (no moving arc out), or a small pocket
            print(f"| {r.start_cell} | - | - | - | reaches {len(walked)} fresh cells |")
            continue
        entries = float(quick[walked].sum())
        rows.append((g / q / cells, b / q / cells, entries / q / cells))
        print(f"| {r.start_cell} | {rows[-1][0]:.3f} | {rows[-1][1]:.3f} | {rows[-1][2]:.3f} | "
              f"{100 * (b / entries - 1):+.1f} % |", flush=True)
    m = np.mean(rows, axis=0)
    print(f"| mean | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} | {100 * (m[1] / m[2] - 1):+.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
