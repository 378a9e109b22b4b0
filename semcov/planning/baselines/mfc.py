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
from typing import Sequence

import numpy as np
from numba import njit

from semcov.planning.baselines.common import match_roots, require_distinct_roots, rooted_part, roots, terrain_graph, walk_plan
from semcov.planning.baselines.stc import stc_path
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import NEIGHBOUR_DC, NEIGHBOUR_DR, bfs_distance, bfs_run
from semcov.core.plans import Plan, PlannerFailure
from semcov.core.team import Robot

NAME = "mfc"
_FAR = np.iinfo(np.int32).max  # distance standing for "unreachable"
_STEPS = tuple(zip(NEIGHBOUR_DR.tolist(), NEIGHBOUR_DC.tolist()))  # the package's one neighbour order


def contracted_bfs_forest(graph: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Breadth-first spanning forest of `graph` from all roots at once (the contracted root):
    `semcov.core.gridsearch.bfs_run` seeded with the starts in team order.

    Returns (parent (R*C,) int64 flat parent, -1 for roots and non-vertices; owner (R*C,) int64
    root index per vertex, -1 if unreached; order: flat vertices in visiting order).
    """
    n_rows, n_cols = graph.shape
    n = n_rows * n_cols
    parent = np.full(n, -1, dtype=np.int64)
    owner = np.full(n, -1, dtype=np.int64)
    dist = np.full(n, -1, dtype=np.int32)
    queue = np.empty(n + len(starts), dtype=np.int64)
    seeds = np.asarray(starts, dtype=np.int64).reshape(-1, 2) @ np.array([n_cols, 1], dtype=np.int64)
    queue[:len(seeds)] = seeds
    dist[seeds] = 0
    owner[seeds] = np.arange(len(seeds))
    count = bfs_run(np.ascontiguousarray(graph, dtype=bool).ravel(), n_rows, n_cols, len(seeds), dist, queue, parent)
    order = queue[:count]
    for f in order[len(seeds):]:  # parents come before their children in the visiting order
        owner[f] = owner[parent[f]]
    return parent, owner, order.tolist()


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
        for rr, cc in ((r + dr, c + dc) for dr, dc in _STEPS):  # any order: each cell is attached once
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
    [B, 2B), each sharing its top vertex with the part it was cut from)). Each list is in pre-order
    (children in the order `children` lists them), the heavy subtrees in the order they are cut
    (post-order of their tops, then child order). Vertices are non-negative ints; the work is done
    by the compiled `split_tree_csr`.
    """
    vertices = {root} | set(children) | {u for kids in children.values() for u in kids}
    n = max(vertices) + 1
    ptr, kids = children_csr(children, n)
    rest, flat, heavy_ptr = split_tree_csr(ptr, kids, root, bound)
    return rest.tolist(), [flat[heavy_ptr[h]:heavy_ptr[h + 1]].tolist() for h in range(len(heavy_ptr) - 1)]


def children_csr(children: dict[int, list[int]], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Children lists of vertices 0..n-1 as CSR arrays (ptr (n + 1,), kids), lists in order."""
    counts = np.zeros(n + 1, dtype=np.int64)
    for v, ks in children.items():
        counts[v + 1] = len(ks)
    ptr = np.cumsum(counts)
    kids = np.empty(int(ptr[-1]), dtype=np.int64)
    for v, ks in children.items():
        kids[ptr[v]:ptr[v + 1]] = ks
    return ptr, kids


def forest_csr(parent: np.ndarray, order: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Children of a forest over vertices 0..n-1 as CSR arrays (ptr (n + 1,), kids), each vertex's
    children in the order they appear in `order` (`parent` -1 for roots)."""
    par = parent[order]
    has = par >= 0
    child, par = order[has], par[has]
    kids = child[np.argsort(par, kind="stable")]
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(par, minlength=n), out=ptr[1:])
    return ptr, kids.astype(np.int64)


@njit(cache=True)
def _preorder_retained(ptr, kids, group_of, u, out, pos, stack):
    """Write into out[pos:] the pre-order of u and its descendants through children whose
    group_of is -1 (edges not cut); returns the next free position. `stack`: scratch."""
    top = 0
    stack[0] = u
    while top >= 0:
        x = stack[top]
        top -= 1
        out[pos] = x
        pos += 1
        for k in range(ptr[x + 1] - 1, ptr[x] - 1, -1):
            if group_of[kids[k]] < 0:
                top += 1
                stack[top] = kids[k]
    return pos


@njit(cache=True)
def _post_order_csr(ptr, kids, root, post, stack, cursor):
    """Post-order (children in order, each before its parent) of the tree under `root` into
    `post`; returns its length. `stack`, `cursor`: scratch (cursor = ptr[:-1] on entry)."""
    m = 0
    top = 0
    stack[0] = root
    while top >= 0:
        v = stack[top]
        if cursor[v] < ptr[v + 1]:
            top += 1
            stack[top] = kids[cursor[v]]
            cursor[v] += 1
        else:
            top -= 1
            post[m] = v
            m += 1
    return m


@njit(cache=True)
def split_tree_csr(ptr, kids, root, bound):
    """`split_tree` on CSR children (ptr (n + 1,), kids): (residual (K,) int64, heavy vertices
    (M,) int64 concatenated, heavy_ptr (H + 1,) int64 offsets), in `split_tree`'s orders.

    Post-order over the tree: a vertex whose children (each weighing its subtree weight + 1)
    total less than B keeps them all; otherwise its children are grouped in order, each group
    cut off as a heavy subtree (with the vertex on top) as soon as it reaches B, and the
    trailing group (below B) stays. Lists are then read off in pre-order through the edges not cut.
    """
    n = ptr.shape[0] - 1
    post = np.empty(n, dtype=np.int64)
    stack = np.empty(n + 1, dtype=np.int64)
    m = _post_order_csr(ptr, kids, root, post, stack, ptr[:-1].copy())
    group_of = np.full(n, -1, dtype=np.int64)  # heavy id of the group a child is cut with, -1 kept
    weight = np.zeros(n, dtype=np.int64)
    tops = np.empty(m, dtype=np.int64)
    first = np.empty(m, dtype=np.int64)
    last = np.empty(m, dtype=np.int64)
    n_heavy = 0
    for q in range(m):
        v = post[q]
        total = 0
        for k in range(ptr[v], ptr[v + 1]):
            total += weight[kids[k]] + 1
        if total < bound:
            weight[v] = total
            continue
        acc = 0
        start = ptr[v]
        for k in range(ptr[v], ptr[v + 1]):
            ch = kids[k]
            acc += weight[ch] + 1
            group_of[ch] = n_heavy
            if acc >= bound:
                tops[n_heavy] = v
                first[n_heavy] = start
                last[n_heavy] = k + 1
                n_heavy += 1
                acc = 0
                start = k + 1
        for k in range(start, ptr[v + 1]):
            group_of[kids[k]] = -1  # the trailing group stays with v
        weight[v] = acc
    rest = np.empty(m, dtype=np.int64)
    n_rest = _preorder_retained(ptr, kids, group_of, root, rest, 0, stack)
    flat = np.empty(m + n_heavy, dtype=np.int64)
    heavy_ptr = np.zeros(n_heavy + 1, dtype=np.int64)
    pos = 0
    for h in range(n_heavy):
        flat[pos] = tops[h]
        pos += 1
        for k in range(first[h], last[h]):
            pos = _preorder_retained(ptr, kids, group_of, kids[k], flat, pos, stack)
        heavy_ptr[h + 1] = pos
    return rest[:n_rest].copy(), flat[:pos].copy(), heavy_ptr


def _match(heavy: list[np.ndarray], dist: np.ndarray, bound: int) -> list[int] | None:
    """Root index per heavy subtree (each root at most once, within distance `bound`), or None."""
    n_roots = dist.shape[0]
    if len(heavy) > n_roots:
        return None
    near = []
    for sub in heavy:
        d = dist[:, sub]
        d = np.where(d < 0, _FAR, d).min(axis=1)
        near.append([i for i in range(n_roots) if d[i] <= bound])
    match_root = match_roots(near, n_roots)
    if match_root is None:
        return None
    out = [-1] * len(heavy)
    for i, j in enumerate(match_root):
        if j >= 0:
            out[j] = i
    return out


def _path_to(dist_i: np.ndarray, graph_flat: np.ndarray, n_cols: int, targets: np.ndarray) -> list[int]:
    """Vertices of a shortest path from the root of `dist_i` to the nearest of `targets`."""
    d = dist_i[targets]
    d = np.where(d < 0, _FAR, d)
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
    ptr, kids = forest_csr(parent, np.asarray(order, dtype=np.int64), n_rows * n_cols)
    dist = np.stack([bfs_distance(graph, int(r), int(c)).ravel() for r, c in starts])
    graph_flat = graph.ravel()
    n_vertices = len(order)

    def attempt(bound: int):
        parts: list[np.ndarray] = []
        heavy: list[np.ndarray] = []
        for i in range(n):
            rest, flat, heavy_ptr = split_tree_csr(ptr, kids, root_flat[i], bound)
            parts.append(rest)
            heavy.extend(flat[heavy_ptr[h]:heavy_ptr[h + 1]] for h in range(len(heavy_ptr) - 1))
        who = _match(heavy, dist, bound)
        if who is None:
            return None
        cover = np.zeros((n, n_rows * n_cols), dtype=bool)
        for i in range(n):
            cover[i, parts[i]] = True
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
