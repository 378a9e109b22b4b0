"""Spanning Tree Coverage (STC) on a 4-connected grid of cells.

Convention of the STC-based baselines (DARP; MFC and LS-MCPP with their default mapping "cell"): a
cell of the semantic grid is a vertex of the terrain graph, and the robot's footprint is half a cell,
so each cell splits into four sub-cells (top-left, top-right, bottom-right, bottom-left). (MFC and
LS-MCPP with mapping "subcell" follow the public reso1 code instead: each cell is a sub-vertex and
the terrain graph is their 2 x 2 contraction; see `semcov.planning.baselines.subcell`.) A spanning tree of a region's cells is
circumnavigated at sub-cell resolution, keeping the tree on one side; the walk visits every
sub-cell of every cell of the tree exactly once and crosses each tree edge twice. Because a cell
is always whole (all four sub-cells exist), odd grid sizes and holes need no special treatment:
any connected set of cells has a spanning tree and so a closed STC tour.

The sub-cell tour is built constructively: each cell starts as a ring of its four sub-cells; a tree
edge between two cells cuts the two facing ring links and joins the rings across the shared side.
Every sub-cell keeps exactly two links, and since a tree has no cycle, the links form one cycle.

Trees are stored as per-cell edge bits: bit 0 = edge to the east neighbour (r, c+1), bit 1 = edge
to the south neighbour (r+1, c).
"""

from __future__ import annotations

import numpy as np
from numba import njit

EAST, SOUTH = 1, 2


@njit(cache=True)
def _find(parent, x):
    root = x
    while parent[root] != root:
        root = parent[root]
    while parent[x] != root:
        nxt = parent[x]
        parent[x] = root
        x = nxt
    return root


@njit(cache=True)
def kruskal_tree(region):
    """Spanning forest of the 4-connected cells of `region` ((R, C) bool) by Kruskal with unit
    weights; edges are taken in a fixed order (all east edges row-major, then all south edges), which
    favours long straight runs. Returns (R, C) uint8 edge bits (see the module docstring)."""
    n_rows, n_cols = region.shape
    parent = np.arange(n_rows * n_cols)
    bits = np.zeros((n_rows, n_cols), dtype=np.uint8)
    for kind in range(2):
        for r in range(n_rows):
            for c in range(n_cols):
                if not region[r, c]:
                    continue
                rr, cc = (r, c + 1) if kind == 0 else (r + 1, c)
                if rr >= n_rows or cc >= n_cols or not region[rr, cc]:
                    continue
                a = _find(parent, r * n_cols + c)
                b = _find(parent, rr * n_cols + cc)
                if a != b:
                    parent[a] = b
                    bits[r, c] |= EAST if kind == 0 else SOUTH
    return bits


@njit(cache=True)
def _link(nb, a, b):
    for k in range(2):
        if nb[a, k] < 0:
            nb[a, k] = b
            break
    for k in range(2):
        if nb[b, k] < 0:
            nb[b, k] = a
            break


@njit(cache=True)
def stc_tour(region, bits, root_r, root_c):
    """Closed STC tour around the tree `bits` restricted to the tree component holding the root.

    Args:
        region: (R, C) bool cells of the tree (only the root's tree component is toured).
        bits: (R, C) uint8 tree edge bits.
        root_r, root_c: start cell; must be in `region`.
    Returns:
        (sub, cells): `sub` is the sub-cell sequence as flat indices on the (2R, 2C) sub-grid, from the
        root's top-left sub-cell, each sub-cell of the toured cells once (4n entries); `cells` is the
        matching cell walk (flat indices on the (R, C) grid, consecutive repeats merged), which starts
        and ends at the root and has 2(n - 1) moves.
    """
    n_rows, n_cols = region.shape
    w = 2 * n_cols
    n_sub = 4 * n_rows * n_cols
    nb = np.full((n_sub, 2), -1, dtype=np.int64)
    for r in range(n_rows):
        for c in range(n_cols):
            if not region[r, c]:
                continue
            tl = (2 * r) * w + 2 * c
            tr = tl + 1
            bl = tl + w
            br = bl + 1
            east = (bits[r, c] & EAST) != 0
            south = (bits[r, c] & SOUTH) != 0
            west = c > 0 and region[r, c - 1] and (bits[r, c - 1] & EAST) != 0
            north = r > 0 and region[r - 1, c] and (bits[r - 1, c] & SOUTH) != 0
            if not north:
                _link(nb, tl, tr)
            if not east:
                _link(nb, tr, br)
            else:
                _link(nb, tr, tr + 1)
                _link(nb, br, br + 1)
            if not south:
                _link(nb, br, bl)
            else:
                _link(nb, bl, bl + w)
                _link(nb, br, br + w)
            if not west:
                _link(nb, bl, tl)
    start = (2 * root_r) * w + 2 * root_c
    sub = np.empty(n_sub, dtype=np.int64)
    sub[0] = start
    count = 1
    prev = -1
    cur = start
    # walk the cycle from the root's top-left sub-cell towards its first recorded link (a fixed
    # choice; either direction visits the same cycle)
    while True:
        nxt = nb[cur, 0] if nb[cur, 0] != prev else nb[cur, 1]
        if nxt == start or nxt < 0:
            break
        sub[count] = nxt
        count += 1
        prev = cur
        cur = nxt
    sub = sub[:count]
    cells = np.empty(count + 1, dtype=np.int64)
    n_cells = 0
    for i in range(count):
        s = sub[i]
        cell = (s // w // 2) * n_cols + (s % w) // 2
        if n_cells == 0 or cells[n_cells - 1] != cell:
            cells[n_cells] = cell
            n_cells += 1
    root = root_r * n_cols + root_c
    if cells[n_cells - 1] != root:
        cells[n_cells] = root
        n_cells += 1
    return sub, cells[:n_cells].copy()


def tree_component(bits: np.ndarray, region: np.ndarray, root: tuple[int, int]) -> np.ndarray:
    """(R, C) bool cells of `region` joined to `root` through tree edges `bits`."""
    n_rows, n_cols = region.shape
    seen = np.zeros_like(region, dtype=bool)
    stack = [tuple(root)]
    seen[root] = True
    while stack:
        r, c = stack.pop()
        nbrs = []
        if bits[r, c] & EAST:
            nbrs.append((r, c + 1))
        if bits[r, c] & SOUTH:
            nbrs.append((r + 1, c))
        if c > 0 and bits[r, c - 1] & EAST:
            nbrs.append((r, c - 1))
        if r > 0 and bits[r - 1, c] & SOUTH:
            nbrs.append((r - 1, c))
        for rr, cc in nbrs:
            if region[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                stack.append((rr, cc))
    return seen


def stc_path(region: np.ndarray, root: tuple[int, int], bits: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """STC coverage walk of a connected region from `root`.

    Args:
        region: (R, C) bool cells to cover; must be 4-connected and contain `root`.
        root: (row, col) start cell.
        bits: optional tree edge bits (default: `kruskal_tree(region)`).
    Returns:
        (path, sub_moves): the (L, 2) int64 cell walk (row, col) from the root back to the root, each
        step 4-connected, and the number of half-cell moves of the closed sub-cell tour (4n).
    """
    region = np.ascontiguousarray(region, dtype=bool)
    if bits is None:
        bits = kruskal_tree(region)
    sub, cells = stc_tour(region, np.ascontiguousarray(bits, dtype=np.uint8), int(root[0]), int(root[1]))
    n_cols = region.shape[1]
    return np.stack([cells // n_cols, cells % n_cols], axis=1), int(len(sub))
