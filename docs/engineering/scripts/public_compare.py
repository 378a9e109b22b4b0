"""Per-instance coverage of the public reso1/LS-MCPP code against semcov's MFC / LS-MCPP in both mappings.

Not part of the package and not run by the tests: it needs a checkout of the public code (GPL-3,
reso1/LS-MCPP, master; networkx, PyYAML and matplotlib from semcov's venv suffice) laid out as the
package its setup.py declares, without installing it (its setup.py also asks for gurobipy):

    git clone <reso1/LS-MCPP> /tmp/pubcode/src
    mkdir -p /tmp/pubcode/pkg && cp -r /tmp/pubcode/src/mcpp /tmp/pubcode/pkg/lsmcpp
    cp -r /tmp/pubcode/src/benchmark /tmp/pubcode/pkg/lsmcpp/benchmark
    LSMCPP_PKG=/tmp/pubcode/pkg python docs/engineering/scripts/public_compare.py run 100 OUT.jsonl
    python docs/engineering/scripts/public_compare.py report OUT.jsonl
    LSMCPP_PKG=/tmp/pubcode/pkg python docs/engineering/scripts/public_compare.py ties 100

`run` plans configurations 0..N-1 of the Table II sweep (seed 0): the public MFC_planner and
LocalSearchMCPP (M = 2000, S = 100, T0 = 1, alpha = 0.1^(1/M), gamma = 0.01, roulette wheel,
composite heuristic, seed = index) on the rooted known cells read as its grid-map instance (every
cell a vertex, unit edge weights), and semcov's planners as the benchmark calls them; every plan is
scored with `semcov.metrics.evaluate`. One JSON line per configuration. `report` prints the
per-instance Pearson r of coverage between the public code and each semcov mode. `ties` compares
the public MFC with itself on the same graphs inserted in reverse order.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time

import networkx as nx
import numpy as np

from semcov.baselines.common import rooted_part, terrain_graph
from semcov.bench.configs import NoStartCell, make_config
from semcov.metrics import evaluate
from semcov.plans import Plan, PlannerFailure, allocation_from_paths
from semcov.planners import make_plan

MODES = [(name, mapping) for name in ("mfc", "lsmcpp") for mapping in ("cell", "subcell")]


def public_instance(cfg, MCPP):
    """The configuration as the public code's grid-map instance: each rooted known cell a vertex
    (key col * rows + row, position (col, row)), unit edges, roots at the start cells."""
    grid, team = cfg.grid, list(cfg.team)
    rows, cols = grid.shape
    rooted = rooted_part(terrain_graph(grid), team)
    G = nx.Graph()
    for r in range(rows):
        for c in range(cols):
            if rooted[r, c]:
                G.add_node(c * rows + r, pos=(c, r))
    for u in list(G.nodes):
        c, r = G.nodes[u]["pos"]
        for cc, rr in ((c + 1, r), (c, r + 1), (c - 1, r), (c, r - 1)):
            if 0 <= cc < cols and 0 <= rr < rows and rooted[rr, cc]:
                G.add_edge(u, cc * rows + rr, weight=1)
    roots = [int(rb.start[1]) * rows + int(rb.start[0]) for rb in team]
    return MCPP(G, roots, f"cfg{cfg.index}", cols, rows, [])


def public_plan(name, sol, shape):
    """A semcov Plan from the public solution: its paths are in half-cell coordinates
    ((col - 0.5) / 2, (row - 0.5) / 2) of the map cells."""
    paths = [np.array([(int(round(2 * y + 0.5)), int(round(2 * x + 0.5))) for x, y in pi], dtype=np.int64).reshape(-1, 2)
             for pi in sol.Pi]
    return Plan(name, allocation_from_paths(paths, shape), paths, 0.0, {})


def run(n: int, out: str, iterations: int = 2000) -> None:
    sys.path.insert(0, os.environ.get("LSMCPP_PKG", "/tmp/pubcode/pkg"))
    sys.setrecursionlimit(100000)
    from lsmcpp.benchmark.instance import MCPP
    from lsmcpp.local_search import LocalSearchMCPP
    from lsmcpp.planners import MFC_planner
    from lsmcpp.pool import PoolType, PrioType, SampleType

    for k in range(n):
        try:
            cfg = make_config(k, 0)
        except NoStartCell:
            continue
        team = list(cfg.team)
        rec: dict = {"k": k}
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # the public code logs every bound it tries
                mc = public_instance(cfg, MCPP)
                t = time.perf_counter()
                sol = MFC_planner(mc)
                rec["pub_mfc_s"] = time.perf_counter() - t
                rec["pub_mfc"] = evaluate(cfg.grid, team, public_plan("mfc", sol, cfg.grid.shape)).coverage_pct
                ls = LocalSearchMCPP(mc, sol, PrioType.CompositeHeur, PoolType.VertexEdgewise, verbose=False)
                t = time.perf_counter()
                sol2, _ = ls.run(M=iterations, S=100, alpha=np.exp(np.log(0.1) / iterations), gamma=0.01,
                                 sample_type=SampleType.RouletteWheel, seed=k)
                rec["pub_ls_s"] = time.perf_counter() - t
                rec["pub_ls"] = evaluate(cfg.grid, team, public_plan("lsmcpp", sol2, cfg.grid.shape)).coverage_pct
        except Exception as err:  # the public code's own failure on this instance
            rec["pub_error"] = f"{type(err).__name__}: {str(err)[:80]}"
        for name, mapping in MODES:
            try:
                plan = make_plan(cfg.grid, team, name, seed=k, mapping=mapping)
                rec[f"{name}_{mapping}"] = evaluate(cfg.grid, team, plan).coverage_pct
            except PlannerFailure as err:
                rec[f"{name}_{mapping}"] = err.reason
        with open(out, "a") as f:
            f.write(json.dumps(rec) + "\n")


def report(path: str) -> None:
    recs = []
    for line in open(path):
        try:
            recs.append(json.loads(line))
        except ValueError:
            continue
    errors = [(r["k"], r["pub_error"]) for r in recs if "pub_error" in r]
    print(f"{len(recs)} configurations; public-code errors: {errors}")
    for pub, name in (("pub_mfc", "mfc"), ("pub_ls", "lsmcpp")):
        for mapping in ("cell", "subcell"):
            key = f"{name}_{mapping}"
            ok = [r for r in recs if pub in r and isinstance(r.get(key), float)]
            a = np.array([r[pub] for r in ok])
            b = np.array([r[key] for r in ok])
            print(f"{key:15s} vs public {name:7s}: n={len(ok)} r={np.corrcoef(a, b)[0, 1]:.3f}, mean {a.mean():.2f} (public) "
                  f"{b.mean():.2f} (semcov), mean |difference| {np.abs(a - b).mean():.2f} points")
    fails = {key: [r["k"] for r in recs if isinstance(r.get(key), str)] for key in (f"{n}_{m}" for n, m in MODES)}
    print("semcov failures (configuration indices):", fails)
    for key in ("pub_mfc_s", "pub_ls_s"):
        print(f"public {key[4:-2]} median runtime {1000 * np.median([r[key] for r in recs if key in r]):.0f} ms")


def ties(n: int) -> None:
    """The public MFC against itself on the same instances with the graph's vertices and edges
    inserted in reverse order (the same graph; only its iteration order, hence its ties, change)."""
    sys.path.insert(0, os.environ.get("LSMCPP_PKG", "/tmp/pubcode/pkg"))
    sys.setrecursionlimit(100000)
    from lsmcpp.benchmark.instance import MCPP
    from lsmcpp.planners import MFC_planner

    pairs = []
    for k in range(n):
        try:
            cfg = make_config(k, 0)
        except NoStartCell:
            continue
        team = list(cfg.team)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                mc = public_instance(cfg, MCPP)
                G2 = nx.Graph()
                G2.add_nodes_from(reversed(list(mc.G.nodes(data=True))))
                G2.add_edges_from(reversed(list(mc.G.edges(data=True))))
                a = MFC_planner(mc)
                b = MFC_planner(MCPP(G2, mc.R, mc.name, mc.width, mc.height, []))
        except Exception:
            continue
        pairs.append([evaluate(cfg.grid, team, public_plan("mfc", s, cfg.grid.shape)).coverage_pct for s in (a, b)])
    x = np.array(pairs)
    print(f"public MFC vs itself, reversed insertion order: n={len(x)} r={np.corrcoef(x[:, 0], x[:, 1])[0, 1]:.3f}, "
          f"identical {(np.abs(x[:, 0] - x[:, 1]) < 1e-9).sum()}, mean |difference| {np.abs(x[:, 0] - x[:, 1]).mean():.2f} points")


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(int(sys.argv[2]), sys.argv[3])
    elif sys.argv[1] == "ties":
        ties(int(sys.argv[2]))
    else:
        report(sys.argv[2])
