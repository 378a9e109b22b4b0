"""The public reso1 / LS-MCPP mapping of an input grid: every map cell a sub-vertex.

MFC and LS-MCPP take a `mapping` parameter. `mapping="cell"` (their default) makes every semantic
cell a terrain vertex with four half-cell sub-vertices (`semcov.planning.baselines.stc`). `mapping="subcell"`
is what the public MFC / LS-MCPP code does with a grid map (its benchmark reads `.map` files into a
graph of free map cells and contracts it): every known cell of the grid is one **sub-vertex**, and
the terrain graph is the **2 x 2 contraction** of those sub-vertices. This module builds that
terrain graph and runs MFC's rooted tree cover on it.

Frame: the grid's (R, C) cells are padded to a (2R', 2C') sub-grid, R' = ceil(R / 2), C' = ceil(C / 2);
sub-vertex (y, x) is map cell (row y, column x); its terrain block is (y // 2, x // 2) (block k holds
rows / columns 2k and 2k + 1, as the public code's rounding of the half-cell coordinates gives).
Padding cells are never sub-vertices. Only the 4-connected components of known cells that hold a
robot's start are mapped (the public code drops the others); the rest is counted in
`uncovered_unrooted`.

Terrain nodes: a block's present sub-vertices form one node, except a block holding exactly one
diagonal pair, whose two sub-vertices are two nodes (the public code's "top" / "bot" split). Two
nodes of 4-adjacent blocks are joined when at least one pair of their sub-vertices faces across the
shared side: a **parallel** edge when both pairs face, otherwise a **single** edge. With unit map
moves the public contraction weighs a parallel edge 0 and a single one 2, then shifts every weight
so the lightest is 1: parallel 1 and single 3 when the graph has a parallel edge, otherwise every
edge 1. The same weights are used here.

Rooted tree cover on the weighted terrain graph (Even et al., as `semcov.planning.baselines.mfc` does with
unit weights): for a bound B, edges heavier than B are dropped (B is infeasible if that splits a
rooted component); the roots are contracted and Kruskal's tree taken over the edges sorted by
weight (stable over block row-major order, east edge before south edge; a root's neighbour joins
through the root listed first); each tree is split bottom-up, a child whose subtree plus edge weighs
at least B cut off alone, the other children grouped greedily in visiting order into groups of
[B, 2B); heavy subtrees are matched to roots within weighted distance B. B is searched as the
public code searches it: if the cover succeeds at the heaviest edge weight w_m, the range is
bracketed by the edge weights where it starts to fail, otherwise it is (w_m / M^2, M w_m) for M
terrain nodes; that range is bisected on whole numbers (a feasible B lowers the upper end to B - 1,
an infeasible one raises the lower end to B + 1), and the first feasible cover whose heaviest
(residual + matched subtree) edge weight is strictly lightest is kept (the joining path is left
out of that weight there too). Robot i's sub-vertex set is the union of its nodes' sub-vertices.

Roots: a robot's start cell is its root sub-vertex; its terrain node is its root. Two robots whose
starts fall in one terrain node cannot both be roots there (the public code fails on this
instance, its contraction removing the same root twice): PlannerFailure "incompatible_roots".

Left out, on purpose: the public code's tie orders (its edge order comes from hash-set iteration)
and its quirks that depend on them; its rooted tree cover also deletes heavy edges from its graph
permanently across bounds. Turning costs (the journal version) are not modelled: every move of a
sub-vertex (one map cell) costs 1.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from semcov.planning.baselines.common import match_roots, post_order, rooted_part, terrain_graph
from semcov.planning.baselines.estc import estc_tour
from semcov.core.grid import SemanticGrid
from semcov.core.plans import PlannerFailure
from semcov.core.team import Robot

PARALLEL, SINGLE = 1, 3  # edge weights after the public contraction's shift (see the module docstring)


@dataclass(frozen=True)
class SubcellTerrain:
    """The contracted terrain graph of one grid under the subcell mapping.

    Attributes:
        full: (2R', 2C') bool sub-vertices (known cells of the rooted components; padding False).
        blocks: (R', C') bool terrain blocks holding at least one sub-vertex.
        node_of: (2R', 2C') int64 terrain node of each sub-vertex, -1 elsewhere.
        node_block: (M, 2) int64 block (row, col) of each node.
        edges: (E, 3) int64 rows (node a, node b, weight), a < b, in the Kruskal tie order.
        roots: (N,) int64 root node of each robot, in team order.
        starts: (N, 2) int64 start sub-vertices (the start cells).
        unrooted: known cells outside the rooted components.
    """

    full: np.ndarray
    blocks: np.ndarray
    node_of: np.ndarray
    node_block: np.ndarray
    edges: np.ndarray
    roots: np.ndarray
    starts: np.ndarray
    unrooted: int

    @property
    def n_nodes(self) -> int:
        return len(self.node_block)

    def subs_of(self, nodes: np.ndarray) -> np.ndarray:
        """(2R', 2C') bool sub-vertices of the terrain nodes flagged in `nodes` ((M,) bool)."""
        inside = self.node_of >= 0
        out = np.zeros(self.node_of.shape, dtype=bool)
        out[inside] = np.asarray(nodes, dtype=bool)[self.node_of[inside]]
        return out


def build_terrain(planner: str, grid: SemanticGrid, team: Sequence[Robot]) -> SubcellTerrain:
    """The subcell-mapping terrain graph of `grid` for `team` (module docstring).

    Raises:
        PlannerFailure: "incompatible_roots" when two robots' start cells fall in one terrain node
            (the same 2 x 2 block, unless the block holds only a diagonal pair with one start on
            each of its two nodes).
    """
    known = terrain_graph(grid)
    rooted = rooted_part(known, team)
    n_rows, n_cols = grid.shape
    h, w = n_rows + n_rows % 2, n_cols + n_cols % 2
    full = np.zeros((h, w), dtype=bool)
    full[:n_rows, :n_cols] = rooted
    node_of = np.full((h, w), -1, dtype=np.int64)
    node_block: list[tuple[int, int]] = []
    for br in range(h // 2):
        for bc in range(w // 2):
            block = full[2 * br:2 * br + 2, 2 * bc:2 * bc + 2]
            if not block.any():
                continue
            diagonal = block.sum() == 2 and block[0, 0] == block[1, 1]
            if diagonal:  # two single-sub-vertex nodes
                for dy, dx in zip(*np.nonzero(block)):
                    node_of[2 * br + dy, 2 * bc + dx] = len(node_block)
                    node_block.append((br, bc))
            else:
                node_of[2 * br:2 * br + 2, 2 * bc:2 * bc + 2][block] = len(node_block)
                node_block.append((br, bc))
    # facing sub-vertex pairs between nodes of adjacent blocks, in block row-major order, east first
    facing: dict[tuple[int, int], int] = {}
    for br in range(h // 2):
        for bc in range(w // 2):
            for kind in range(2):  # 0: east side, 1: south side
                for k in range(2):
                    if kind == 0:
                        a, b = (2 * br + k, 2 * bc + 1), (2 * br + k, 2 * bc + 2)
                    else:
                        a, b = (2 * br + 1, 2 * bc + k), (2 * br + 2, 2 * bc + k)
                    if b[0] >= h or b[1] >= w or not (full[a] and full[b]):
                        continue
                    key = (int(node_of[a]), int(node_of[b]))
                    facing[key] = facing.get(key, 0) + 1
    has_parallel = any(v == 2 for v in facing.values())
    edges = [(min(a, b), max(a, b), PARALLEL if v == 2 else (SINGLE if has_parallel else PARALLEL))
             for (a, b), v in facing.items()]
    starts = np.array([robot.start for robot in team], dtype=np.int64).reshape(-1, 2)
    roots = np.array([node_of[int(r), int(c)] for r, c in starts], dtype=np.int64)
    seen: dict[int, str] = {}
    for robot, node in zip(team, roots):
        if int(node) in seen:
            r, c = robot.start
            raise PlannerFailure(
                planner,
                "incompatible_roots",
                f"robots {seen[int(node)]!r} and {robot.name!r} start in the same terrain vertex (the 2 x 2 block "
                f"of cells at rows {2 * (r // 2)}-{2 * (r // 2) + 1}, columns {2 * (c // 2)}-{2 * (c // 2) + 1}); "
                "mapping='subcell' needs a distinct root vertex per robot, as the public code does",
            )
        seen[int(node)] = robot.name
    return SubcellTerrain(
        full=full,
        blocks=np.asarray(full.reshape(h // 2, 2, w // 2, 2).any(axis=(1, 3))),
        node_of=node_of,
        node_block=np.array(node_block, dtype=np.int64).reshape(-1, 2),
        edges=np.array(edges, dtype=np.int64).reshape(-1, 3),
        roots=roots,
        starts=starts,
        unrooted=int((known & ~rooted).sum()),
    )


def _find(parent: list[int], x: int) -> int:
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


def _components(n: int, edges: np.ndarray) -> int:
    parent = list(range(n))
    count = n
    for a, b, _ in edges:
        ra, rb = _find(parent, int(a)), _find(parent, int(b))
        if ra != rb:
            parent[ra] = rb
            count -= 1
    return count


def _dijkstra(adj: list[list[tuple[int, int]]], source: int, limit: int) -> tuple[dict[int, int], dict[int, int]]:
    """Weighted distances (at most `limit`) and predecessors from `source`."""
    dist, pred = {source: 0}, {source: -1}
    heap = [(0, source)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for u, wt in adj[v]:
            nd = d + wt
            if nd <= limit and nd < dist.get(u, limit + 1):
                dist[u], pred[u] = nd, v
                heapq.heappush(heap, (nd, u))
    return dist, pred


def _forest(n: int, edges: np.ndarray, roots: np.ndarray) -> dict[int, list[tuple[int, int]]]:
    """Kruskal's forest of the root-contracted graph: children (node, edge weight) per node, each
    tree hanging from one root."""
    root_index = {int(r): i for i, r in enumerate(roots)}
    hyper = n  # the contracted root
    # a root's neighbour joins the contracted root once, through the lightest edge (first root on ties)
    attach: dict[int, tuple[int, int, int]] = {}  # neighbour -> (root, weight, edge position)
    contracted = []
    for pos, (a, b, wt) in enumerate(edges):
        a, b, wt = int(a), int(b), int(wt)
        if a in root_index and b in root_index:
            continue
        if a in root_index or b in root_index:
            r, v = (a, b) if a in root_index else (b, a)
            old = attach.get(v)
            if old is None or wt < old[1] or (wt == old[1] and root_index[r] < root_index[old[0]]):
                attach[v] = (r, wt, pos)
            continue
        contracted.append((wt, pos, a, b))
    for v, (r, wt, pos) in attach.items():
        contracted.append((wt, pos, hyper, v))
    contracted.sort(key=lambda e: (e[0], e[1]))
    parent = list(range(n + 1))
    adj: dict[int, list[tuple[int, int]]] = {}
    for wt, _, a, b in contracted:
        ra, rb = _find(parent, a), _find(parent, b)
        if ra == rb:
            continue
        parent[ra] = rb
        if a == hyper:
            a = attach[b][0]
        adj.setdefault(a, []).append((b, wt))
        adj.setdefault(b, []).append((a, wt))
    children: dict[int, list[tuple[int, int]]] = {}
    seen = set(int(r) for r in roots)
    for r in roots:
        stack = [int(r)]
        while stack:
            v = stack.pop()
            for u, wt in adj.get(v, []):
                if u not in seen:
                    seen.add(u)
                    children.setdefault(v, []).append((u, wt))
                    stack.append(u)
    return children


def _split(children: dict[int, list[tuple[int, int]]], root: int, bound: int) -> tuple[list[int], int, list[tuple[list[int], int]]]:
    """Even et al.'s decomposition of one weighted rooted tree: (residual nodes, residual weight
    (< B), heavy subtrees as (nodes, weight in [B, 2B)), each sharing its top node with the part it
    was cut from)."""
    post = post_order(root, lambda v: [ch for ch, _ in children.get(v, [])])
    weight: dict[int, int] = {}
    rest: dict[int, list[int]] = {}
    heavy: list[tuple[list[int], int]] = []
    for v in post:
        keep, group, acc = [], [], 0
        for ch, wt in children.get(v, []):
            part = weight[ch] + wt
            if part >= bound:
                heavy.append(([v] + rest.pop(ch), part))
                continue
            group.append(ch)
            acc += part
            if acc >= bound:
                heavy.append(([v] + [u for g in group for u in rest.pop(g)], acc))
                group, acc = [], 0
        keep = group
        weight[v] = acc
        rest[v] = [v] + [u for ch in keep for u in rest.pop(ch)]
    return rest[root], weight[root], heavy


def weighted_tree_cover(terrain: SubcellTerrain, planner: str = "mfc") -> tuple[np.ndarray, dict]:
    """MFC's rooted tree cover of the subcell terrain graph (module docstring).

    Returns (cover (N, M) bool terrain nodes per robot, each set connected and holding the robot's
    root; info with the bound B, the bounds tried and each robot's residual + subtree edge weight).
    """
    n, k = terrain.n_nodes, len(terrain.roots)
    edges = terrain.edges
    n_comp = _components(n, edges)
    total = int(edges[:, 2].sum()) if len(edges) else 0

    def attempt(bound: int):
        kept = edges[edges[:, 2] <= bound] if len(edges) else edges
        if _components(n, kept) != n_comp:
            return None
        children = _forest(n, kept, terrain.roots)
        parts = [_split(children, int(r), bound) for r in terrain.roots]
        heavy = [h for _, _, hs in parts for h in hs]
        if len(heavy) > k:
            return None
        adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
        for a, b, wt in kept:
            adj[int(a)].append((int(b), int(wt)))
            adj[int(b)].append((int(a), int(wt)))
        reach = [_dijkstra(adj, int(r), bound) for r in terrain.roots]
        near = [[i for i in range(k) if any(v in reach[i][0] for v in nodes)] for nodes, _ in heavy]
        match_root = match_roots(near, k)
        if match_root is None:
            return None
        cover = np.zeros((k, n), dtype=bool)
        weights = []
        for i in range(k):
            cover[i, parts[i][0]] = True
            wt = parts[i][1]
            j = match_root[i]
            if j >= 0:
                nodes, hw = heavy[j]
                cover[i, nodes] = True
                wt += hw
                dist, pred = reach[i]
                v = min((u for u in nodes if u in dist), key=lambda u: (dist[u], u))
                while v >= 0:
                    cover[i, v] = True
                    v = pred[v]
            weights.append(int(wt))
        return cover, weights

    tried = 0

    def run(bound: int):
        nonlocal tried
        tried += 1
        return attempt(bound)

    # the search range of B, as the public code sets it from the sorted edge weights w_1 <= .. <= w_m
    weights_sorted = sorted({int(v) for v in edges[:, 2]}) if len(edges) else [1]
    w_max = weights_sorted[-1]
    lo: float
    hi: float
    if run(w_max) is not None:
        lo, hi = 1, weights_sorted[0]  # feasible at every edge weight
        ok = w_max
        for wi in reversed(weights_sorted[:-1]):
            if run(wi) is None:  # infeasible at w_i, feasible at the next weight up
                if ok / wi <= n * n:
                    lo, hi = wi, ok
                elif run(n * n * wi) is not None:
                    lo, hi = wi, n * n * wi
                else:
                    lo, hi = ok, 4 * ok
                break
            ok = wi
    else:
        lo, hi = w_max / (n * n), n * w_max
    best, best_bound = None, -1
    first, last = float(lo), float(hi)
    while first <= last:
        mid = (first + last) // 2
        res = run(int(mid))
        if res is None:
            first = mid + 1
        else:
            if best is None or max(res[1]) < max(best[1]):  # ties keep the cover found first
                best, best_bound = res, int(mid)
            last = mid - 1
    if best is None:  # not reached on connected graphs; B = the total edge weight always succeeds
        best, best_bound = run(max(1, total)), max(1, total)
        if best is None:
            raise PlannerFailure(planner, "internal_error", "the rooted tree cover failed at B = total edge weight")
    cover, weights = best
    return cover, {"bound": int(best_bound), "bounds_tried": tried, "tree_weights": weights}


def subcell_tours(planner: str, terrain: SubcellTerrain, subs: np.ndarray) -> tuple[list[np.ndarray], list[int]]:
    """One closed ESTC tour per sub-vertex set (`subs` (N, 2R', 2C') bool), from the robot's start
    cell; each tour is a walk of map cells ((L, 2) int64 rows (row, col), 4-connected steps, from the
    start back to it). Returns (walks, moves per walk).

    Raises:
        PlannerFailure: "internal_error" if a set is not connected.
    """
    w = subs.shape[2]
    paths, moves = [], []
    for i in range(len(subs)):
        sy, sx = (int(v) for v in terrain.starts[i])
        tour = estc_tour(np.ascontiguousarray(subs[i]), sy, sx)
        covered = np.zeros(subs[i].size, dtype=bool)
        covered[tour] = True
        if not (covered.reshape(subs[i].shape) == subs[i]).all():
            raise PlannerFailure(planner, "internal_error", f"robot {i}'s sub-vertex set is not connected")
        paths.append(np.stack([tour // w, tour % w], axis=1).astype(np.int64))
        moves.append(int(len(tour) - 1))
    return paths, moves
