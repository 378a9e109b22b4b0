"""MFC: multi-robot forest coverage by rooted tree cover (Zheng, Koenig et al., 2010), then STC.

Two mappings of the grid onto MFC's graphs (`mapping`):
- "cell" (the default, described below): every semantic cell is a terrain vertex with four
  half-cell sub-vertices; the cover is planned on cells and each robot walks an STC tour.
- "subcell": the public reso1 / LS-MCPP code's mapping of a grid map. Every known cell is a
  sub-vertex, the terrain graph is the 2 x 2 contraction of the sub-vertices (partial blocks
  included, parallel edges weighing 1 and single-pair edges 3), the rooted tree cover runs on that
  weighted graph and each robot walks an ESTC tour of map cells; two robots starting in one terrain
  vertex fail with "incompatible_roots". Details in `semcov.planning.baselines.subcell`.

With mapping "cell", the terrain graph is the shared graph of known cells, 4-connected, unweighted
(every edge costs one cell step; a tree's weight is its number of edges). MFC looks for N trees, tree i holding robot
i's start, that together cover every vertex while the heaviest tree stays light, using the
rooted-tree-cover approximation of Even et al. for a bound B:

1. contract all roots into one vertex and take a minimum spanning tree of the contracted graph
   (with unit weights every spanning tree is minimum; by default we take the breadth-first tree
   from the contracted root, visiting neighbours up, down, left, right, and `spanning_tree=
   "kruskal"` takes Kruskal's tree in a grid graph's edge order instead); un-contracting it gives
   one tree per root;
2. split each tree bottom-up: at a vertex v whose remaining subtree weighs at least B while every
   child's remaining subtree (plus its edge to v) weighs less, group the children greedily, in
   visiting order, into groups weighing in [B, 2B); each group together with v is cut off as a
   heavy subtree; what weighs less than B stays attached. The part left at each root weighs < B;
3. match heavy subtrees to roots, a root taking at most one heavy subtree within graph distance B
   of it (bipartite matching by augmenting paths). B is feasible when every heavy subtree is
   matched; robot i then covers its residual tree, the matched subtree and a shortest path joining
   them (weight < 4B).

B is searched by bisection over 1..|V| (a feasible B moves the upper end down, an infeasible one
the lower end up); of the feasible bounds tried, the one whose heaviest tree is lightest is kept
(ties: the smaller B), as the reference implementation does. Each robot's coverage walk is an
STC tour of a spanning tree of its vertex set (same number of edges, so the same cost, as the
union of its parts).

Vertices in components of the shared graph that hold no root cannot be covered by any tree; they
are left out and counted in `info["uncovered_unrooted"]`. Two robots on one start cell cannot be
told apart once the roots are contracted: that fails with reason "incompatible_roots".
"""

from __future__ import annotations

import time
from collections import deque
from typing import Sequence

import numpy as np

from semcov.planning.baselines.common import match_roots, post_order, require_distinct_roots, rooted_part, roots, terrain_graph, walk_plan
from semcov.planning.baselines.stc import stc_path
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import bfs_distance
from semcov.core.plans import Plan, PlannerFailure
from semcov.core.team import Robot

NAME = "mfc"
_STEPS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def contracted_bfs_forest(graph: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Breadth-first spanning forest of `graph` from all roots at once (the contracted root).

    Returns (parent (R*C,) int64 flat parent, -1 for roots and non-vertices; owner (R*C,) int64
    root index per vertex, -1 if unreached; order: flat vertices in visiting order).
    """
    n_rows, n_cols = graph.shape
    parent = np.full(n_rows * n_cols, -1, dtype=np.int64)
    owner = np.full(n_rows * n_cols, -1, dtype=np.int64)
    queue: deque[int] = deque()
    order: list[int] = []
    for i, (r, c) in enumerate(starts):
        f = int(r) * n_cols + int(c)
        owner[f] = i
        queue.append(f)
    while queue:
        f = queue.popleft()
        order.append(f)
        r, c = divmod(f, n_cols)
        for dr, dc in _STEPS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_rows and 0 <= cc < n_cols and graph[rr, cc]:
                g = rr * n_cols + cc
                if owner[g] < 0:
                    owner[g] = owner[f]
                    parent[g] = f
                    queue.append(g)
    return parent, owner, order


def contracted_kruskal_forest(graph: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Kruskal spanning forest of `graph` with the roots contracted, unit weights.

    Edge order (all weights tie): cell by cell in row-major order, each non-root cell's south
    edge, its east edge, then its edge to the contracted root if it borders a start (through the
    first such robot in team order); edges into start cells other than that one are dropped. This
    is the order in which a reference implementation built on a networkx grid graph meets them. Returns the same triple as
    `contracted_bfs_forest` (parent, owner, a top-down vertex order).
    """
    n_rows, n_cols = graph.shape
    n = n_rows * n_cols
    root_of = {int(r) * n_cols + int(c): i for i, (r, c) in enumerate(starts)}
    uf = np.arange(n + 1)  # index n is the contracted root

    def find(x):
        while uf[x] != x:
            uf[x] = uf[uf[x]]
            x = uf[x]
        return x

    # each non-root cell joins the contracted root through the first robot (team order) it borders
    attach: dict[int, int] = {}
    for i, (r, c) in enumerate(starts):
        r, c = int(r), int(c)
        for rr, cc in ((r - 1, c), (r, c - 1), (r + 1, c), (r, c + 1)):
            if 0 <= rr < n_rows and 0 <= cc < n_cols and graph[rr, cc]:
                g = rr * n_cols + cc
                if g not in root_of and g not in attach:
                    attach[g] = i
    adj: dict[int, list[int]] = {}

    def join(f: int, g: int, a: int, b: int) -> None:
        uf[a] = b
        adj.setdefault(f, []).append(g)
        adj.setdefault(g, []).append(f)

    for f in np.flatnonzero(graph.ravel()):
        f = int(f)
        if f in root_of:
            continue
        r, c = divmod(f, n_cols)
        for rr, cc in ((r + 1, c), (r, c + 1)):
            if rr < n_rows and cc < n_cols and graph[rr, cc] and rr * n_cols + cc not in root_of:
                g = rr * n_cols + cc
                a, b = find(f), find(g)
                if a != b:
                    join(f, g, a, b)
        if f in attach:
            a, b = find(f), find(n)
            if a != b:
                i = attach[f]
                join(int(starts[i][0]) * n_cols + int(starts[i][1]), f, a, b)
    parent = np.full(n, -1, dtype=np.int64)
    owner = np.full(n, -1, dtype=np.int64)
    order: list[int] = []
    for i, (r, c) in enumerate(starts):
        f = int(r) * n_cols + int(c)
        owner[f] = i
        stack = [f]
        while stack:
            v = stack.pop()
            order.append(v)
            for w in adj.get(v, []):
                if owner[w] < 0 and w not in root_of:
                    owner[w] = i
                    parent[w] = v
                    stack.append(w)
    return parent, owner, order


def split_tree(children: dict[int, list[int]], root: int, bound: int) -> tuple[list[int], list[list[int]]]:
    """Even et al.'s decomposition of one rooted unit-weight tree for bound B = `bound`.

    Returns (residual vertices at the root (weight < B), heavy subtrees as vertex lists (weights in
    [B, 2B), each sharing its top vertex with the part it was cut from)).
    """
    heavy: list[list[int]] = []
    rest: dict[int, list[int]] = {}
    weight: dict[int, int] = {}
    post = post_order(root, lambda v: children.get(v, []))
    for v in post:
        kids = children.get(v, [])
        total = sum(weight[ch] + 1 for ch in kids)
        if total < bound:
            weight[v] = total
            rest[v] = [v] + [u for ch in kids for u in rest.pop(ch)]
            continue
        keep, group, acc = [], [], 0
        for ch in kids:
            group.append(ch)
            acc += weight[ch] + 1
            if acc >= bound:
                heavy.append([v] + [u for g in group for u in rest.pop(g)])
                group, acc = [], 0
        keep = group
        weight[v] = acc
        rest[v] = [v] + [u for ch in keep for u in rest.pop(ch)]
    return rest[root], heavy


def _match(heavy: list[list[int]], dist: np.ndarray, bound: int) -> list[int] | None:
    """Root index per heavy subtree (each root at most once, within distance `bound`), or None."""
    n_roots = dist.shape[0]
    if len(heavy) > n_roots:
        return None
    near = []
    for sub in heavy:
        d = dist[:, sub]
        d = np.where(d < 0, np.iinfo(np.int32).max, d).min(axis=1)
        near.append([i for i in range(n_roots) if d[i] <= bound])
    match_root = match_roots(near, n_roots)
    if match_root is None:
        return None
    out = [-1] * len(heavy)
    for i, j in enumerate(match_root):
        if j >= 0:
            out[j] = i
    return out


def _path_to(dist_i: np.ndarray, graph_flat: np.ndarray, n_cols: int, targets: list[int]) -> list[int]:
    """Vertices of a shortest path from the root of `dist_i` to the nearest of `targets`."""
    d = dist_i[targets]
    d = np.where(d < 0, np.iinfo(np.int32).max, d)
    cur = targets[int(np.argmin(d))]
    path = [cur]
    n_rows = len(dist_i) // n_cols
    while dist_i[cur] > 0:
        r, c = divmod(cur, n_cols)
        for dr, dc in _STEPS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_rows and 0 <= cc < n_cols:
                g = rr * n_cols + cc
                if graph_flat[g] and dist_i[g] == dist_i[cur] - 1:
                    cur = g
                    break
        path.append(cur)
    return path


def rooted_tree_cover(graph: np.ndarray, starts: np.ndarray, tree: str = "bfs") -> tuple[np.ndarray, dict]:
    """MFC's rooted tree cover of the connected parts of `graph` that hold a root.

    Args:
        graph: (R, C) bool terrain vertices.
        starts: (N, 2) distinct root cells on `graph`.
    Returns:
        (cover, info): cover is (N, R, C) bool, robot i's vertex set (connected, holding its root;
        sets may overlap); info has the bound B and the tree weights.
    """
    n_rows, n_cols = graph.shape
    n = len(starts)
    forest = contracted_kruskal_forest if tree == "kruskal" else contracted_bfs_forest
    parent, owner, order = forest(graph, starts)
    root_flat = [int(r) * n_cols + int(c) for r, c in starts]
    children: dict[int, list[int]] = {}
    for f in order:
        if parent[f] >= 0:
            children.setdefault(int(parent[f]), []).append(f)
    dist = np.stack([bfs_distance(graph, int(r), int(c)).ravel() for r, c in starts])
    graph_flat = graph.ravel()
    n_vertices = len(order)

    def attempt(bound: int):
        parts = [split_tree(children, root_flat[i], bound) for i in range(n)]
        heavy = [h for _, hs in parts for h in hs]
        who = _match(heavy, dist, bound)
        if who is None:
            return None
        cover = np.zeros((n, n_rows * n_cols), dtype=bool)
        for i in range(n):
            cover[i, parts[i][0]] = True
        for sub, i in zip(heavy, who):
            cover[i, sub] = True
            cover[i, _path_to(dist[i], graph_flat, n_cols, sub)] = True
        return cover

    def heaviest(cover):
        return int(cover.sum(axis=1).max()) - 1

    lo, hi = 1, max(1, n_vertices)
    best, best_bound = attempt(hi), hi
    assert best is not None, "B = |V| admits no heavy subtree"
    tried = 1
    while lo < hi:
        mid = (lo + hi) // 2
        cover = attempt(mid)
        tried += 1
        if cover is None:
            lo = mid + 1
        else:
            if heaviest(cover) <= heaviest(best):
                best, best_bound = cover, mid
            hi = mid
    cover = best.reshape(n, n_rows, n_cols)
    return cover, {"bound": int(best_bound), "bounds_tried": tried, "tree_weights": [int(cover[i].sum()) - 1 for i in range(n)]}


MAPPINGS = ("cell", "subcell")


def plan_mfc(
    grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, spanning_tree: str | None = None, mapping: str = "cell"
) -> Plan:
    """Capability-blind MFC on the shared terrain graph (module docstring). `seed` is unused.

    Args:
        spanning_tree: minimum spanning tree of the contracted graph, mapping "cell" only: "bfs"
            (breadth-first from the contracted root, the default) or "kruskal"
            (`contracted_kruskal_forest`); with unit weights both are minimum, they differ only in
            how ties are broken. Mapping "subcell" always takes Kruskal's tree of its weighted
            terrain graph (None or "kruskal").
        mapping: "cell" (each semantic cell a terrain vertex with four half-cell sub-vertices,
            STC tours) or "subcell" (the public reso1 code's: each known cell a sub-vertex, the
            terrain graph its weighted 2 x 2 contraction, ESTC tours of map cells;
            `semcov.planning.baselines.subcell`).
    Raises:
        PlannerFailure: "incompatible_roots" when two robots share a start cell (mapping "cell")
            or a terrain vertex (mapping "subcell"); "bad_parameters" for an unknown
            `spanning_tree` or `mapping`, or "bfs" with mapping "subcell".
    """
    del seed
    if mapping not in MAPPINGS:
        raise PlannerFailure(NAME, "bad_parameters", f"mapping must be 'cell' or 'subcell', got {mapping!r}")
    if mapping == "subcell":
        if spanning_tree not in (None, "kruskal"):
            raise PlannerFailure(NAME, "bad_parameters", "mapping='subcell' takes Kruskal's tree of the weighted terrain "
                                 f"graph: spanning_tree must be None or 'kruskal', got {spanning_tree!r}")
        return _plan_mfc_subcell(grid, team)
    spanning_tree = "bfs" if spanning_tree is None else spanning_tree
    if spanning_tree not in ("bfs", "kruskal"):
        raise PlannerFailure(NAME, "bad_parameters", f"spanning_tree must be 'bfs' or 'kruskal', got {spanning_tree!r}")
    t0 = time.perf_counter()
    require_distinct_roots(NAME, team)
    graph = terrain_graph(grid)
    rooted = rooted_part(graph, team)
    starts = roots(team)
    cover, info = rooted_tree_cover(rooted, starts, tree=spanning_tree)
    plan = cover_plan(NAME, grid, cover, starts)
    plan.info.update(info)
    plan.info.update({"mapping": "cell", "uncovered_unrooted": int((graph & ~rooted).sum()),
                      "seconds": time.perf_counter() - t0})
    return plan


def _plan_mfc_subcell(grid: SemanticGrid, team: Sequence[Robot]) -> Plan:
    """MFC under the subcell mapping: weighted rooted tree cover of the contracted terrain graph,
    then one ESTC tour of map cells per robot (allocation = unique cells of each walk)."""
    from semcov.planning.baselines.subcell import build_terrain, subcell_tours, weighted_tree_cover

    t0 = time.perf_counter()
    terrain = build_terrain(NAME, grid, team)
    cover, info = weighted_tree_cover(terrain, NAME)
    subs = np.stack([terrain.subs_of(cover[i]) for i in range(len(team))])
    paths, moves = subcell_tours(NAME, terrain, subs)
    plan = walk_plan(NAME, paths, grid.shape, {"subcell_tour_moves": moves})
    plan.info.update(info)
    plan.info.update({"mapping": "subcell", "uncovered_unrooted": terrain.unrooted, "seconds": time.perf_counter() - t0})
    return plan


def cover_plan(name: str, grid: SemanticGrid, cover: np.ndarray, starts: np.ndarray) -> Plan:
    """Plan with one STC walk per vertex set of `cover`; allocation = unique cells of each walk."""
    paths, tour = [], []
    for i in range(len(cover)):
        path, sub_moves = stc_path(cover[i], tuple(starts[i]))
        if len(np.unique(path[:, 0] * grid.shape[1] + path[:, 1])) != int(cover[i].sum()):
            raise PlannerFailure(name, "internal_error", f"robot {i}'s vertex set is not connected")
        paths.append(path)
        tour.append(sub_moves)
    return walk_plan(name, paths, grid.shape, {"subcell_tour_moves": tour})
