"""Extended STC (ESTC) on half-cell sub-vertices: cost and closed coverage tour of a sub-vertex set.

Frame: a grid of R x C cells has a (2R, 2C) sub-grid; sub-vertex (y, x) lies in cell (y // 2, x // 2)
(row down, column right, as the cell grid). A robot's set D is a 4-connected set of sub-vertices
that may cover only part of a cell. One move between 4-adjacent sub-vertices is one half-cell move.

Construction (an Euler-tour form of ESTC, written for this project):
- each cell's sub-vertices in D form one or two nodes of the reduced graph: one node unless the cell
  holds exactly two diagonal sub-vertices, which become two single-sub-vertex nodes;
- each node carries a closed walk through its sub-vertices (its "ring"): the 4-cycle of a complete
  cell (4 moves), out-and-back along an L of three sub-vertices (4 moves), there-and-back between
  two adjacent ones (2 moves), nothing for one;
- two nodes of 4-adjacent cells are joined along a spanning tree of the reduced graph, preferring
  *parallel* joins (all four sub-vertices along the shared side are in D): a parallel join cuts
  the ring link on each side and adds the two crossing links (no extra moves, as in STC); any
  other tree edge is a single facing sub-vertex pair, crossed there and back (2 extra moves);
- every sub-vertex then has even degree and the multigraph is connected, so it has an Euler
  circuit, which is the coverage tour from the start sub-vertex.
Its cost is sum(ring) + 2 (k - 1) half-cell moves, k being the number of components of the nodes
under parallel joins (the fewest non-parallel tree edges, as the reference's modified Kruskal
prefers edges between complete nodes). On whole cells it is exactly STC: 4n moves for n cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from semcov.core.gridsearch import NEIGHBOUR_DC, NEIGHBOUR_DR
from semcov.planning.baselines.stc import _find  # union-find root with path compression

# sub-vertex bits of a cell: top-left, top-right, bottom-left, bottom-right
TL, TR, BL, BR = 1, 2, 4, 8
# direction codes 0 up, 1 down, 2 left, 3 right: the package's one neighbour order
_DY = tuple(int(v) for v in NEIGHBOUR_DR)
_DX = tuple(int(v) for v in NEIGHBOUR_DC)


@njit(cache=True)
def cell_bits(sub, r, c):
    """Bit mask (TL=1, TR=2, BL=4, BR=8) of cell (r, c)'s sub-vertices present in `sub`."""
    y = 2 * r
    x = 2 * c
    return ((1 if sub[y, x] else 0) | (2 if sub[y, x + 1] else 0)
            | (4 if sub[y + 1, x] else 0) | (8 if sub[y + 1, x + 1] else 0))


@njit(cache=True)
def _ring(bits):
    n = (bits & 1) + ((bits >> 1) & 1) + ((bits >> 2) & 1) + ((bits >> 3) & 1)
    if n >= 3:
        return 4
    if n == 2 and bits != 9 and bits != 6:
        return 2
    return 0


@njit(cache=True)
def _node(sub_bits, y, x, n_cols):
    """Reduced-graph node of sub-vertex (y, x): 2 * cell + (1 for the second diagonal one)."""
    cell = (y // 2) * n_cols + x // 2
    k = 0
    if sub_bits == 9 or sub_bits == 6:
        k = 1 if (y % 2) == 1 else 0
    return 2 * cell + k


@njit(cache=True)
def _parallel_h(sub, r, c):
    """All four sub-vertices along the side between cells (r, c) and (r, c + 1) are in `sub`."""
    y = 2 * r
    x = 2 * c + 1
    return sub[y, x] and sub[y + 1, x] and sub[y, x + 1] and sub[y + 1, x + 1]


@njit(cache=True)
def _parallel_v(sub, r, c):
    """All four sub-vertices along the side between cells (r, c) and (r + 1, c) are in `sub`."""
    y = 2 * r + 1
    x = 2 * c
    return sub[y, x] and sub[y, x + 1] and sub[y + 1, x] and sub[y + 1, x + 1]


@njit(cache=True)
def _parallel_joins(sub, parent, mult):
    """Join, in row-major order (east side, then south side of each cell), the ring nodes of
    cells whose shared side holds four sub-vertices (`_parallel_h`, `_parallel_v`), as long as
    they are not joined yet (union-find `parent` over ring nodes 2 * cell + k). Where `mult` (the
    link multiplicities of `estc_tour`) is not empty, each join cuts one ring link on either side
    and adds the two crossings. Returns the number of joins."""
    n_rows = sub.shape[0] // 2
    n_cols = sub.shape[1] // 2
    links = mult.shape[0] > 0
    joins = 0
    for r in range(n_rows):
        for c in range(n_cols):
            if c + 1 < n_cols and _parallel_h(sub, r, c):
                a = _find(parent, 2 * (r * n_cols + c))
                b = _find(parent, 2 * (r * n_cols + c + 1))
                if a != b:
                    parent[a] = b
                    joins += 1
                    if links:
                        y = 2 * r
                        x = 2 * c + 1
                        _add(mult, y, x, 1, -1)
                        _add(mult, y, x + 1, 1, -1)
                        _add(mult, y, x, 3, 1)
                        _add(mult, y + 1, x, 3, 1)
            if r + 1 < n_rows and _parallel_v(sub, r, c):
                a = _find(parent, 2 * (r * n_cols + c))
                b = _find(parent, 2 * ((r + 1) * n_cols + c))
                if a != b:
                    parent[a] = b
                    joins += 1
                    if links:
                        y = 2 * r + 1
                        x = 2 * c
                        _add(mult, y, x, 3, -1)
                        _add(mult, y + 1, x, 3, -1)
                        _add(mult, y, x, 1, 1)
                        _add(mult, y, x + 1, 1, 1)
    return joins


@njit(cache=True)
def estc_cost(sub):
    """ESTC tour length, in half-cell moves, of the (2R, 2C) bool sub-vertex set `sub` (assumed
    4-connected; see the module docstring)."""
    n_rows = sub.shape[0] // 2
    n_cols = sub.shape[1] // 2
    parent = np.arange(2 * n_rows * n_cols)
    ring = 0
    nodes = 0
    for r in range(n_rows):
        for c in range(n_cols):
            b = cell_bits(sub, r, c)
            if b == 0:
                continue
            ring += _ring(b)
            nodes += 2 if (b == 9 or b == 6) else 1
    if nodes == 0:
        return 0
    joins = _parallel_joins(sub, parent, np.zeros((0, 0, 4), dtype=np.int64))
    return ring + 2 * (nodes - joins - 1)


@njit(cache=True)
def _add(mult, y, x, d, k):
    mult[y, x, d] += k
    mult[y + _DY[d], x + _DX[d], d ^ 1] += k


@njit(cache=True)
def estc_tour(sub, start_y, start_x):
    """Closed ESTC coverage tour of `sub` ((2R, 2C) bool, 4-connected, holding the start).

    Returns an (L,) int64 array of flat sub-vertex indices (y * 2C + x) from the start back to it,
    each step between 4-adjacent sub-vertices, visiting every sub-vertex of `sub`; L - 1 equals
    `estc_cost(sub)`. Direction codes of the link multiplicities: 0 up, 1 down, 2 left, 3 right.
    """
    h, w = sub.shape
    n_rows = h // 2
    n_cols = w // 2
    mult = np.zeros((h, w, 4), dtype=np.int64)
    bits = np.zeros((n_rows, n_cols), dtype=np.int64)
    for r in range(n_rows):
        for c in range(n_cols):
            b = cell_bits(sub, r, c)
            bits[r, c] = b
            y = 2 * r
            x = 2 * c
            n = (b & 1) + ((b >> 1) & 1) + ((b >> 2) & 1) + ((b >> 3) & 1)
            if n == 4:
                _add(mult, y, x, 3, 1)
                _add(mult, y, x + 1, 1, 1)
                _add(mult, y + 1, x + 1, 2, 1)
                _add(mult, y + 1, x, 0, 1)
            elif n == 3:
                # the middle of the L is diagonal to the missing sub-vertex; both arms out and back
                if (b & TL) == 0:
                    _add(mult, y + 1, x + 1, 0, 2)
                    _add(mult, y + 1, x + 1, 2, 2)
                elif (b & TR) == 0:
                    _add(mult, y + 1, x, 0, 2)
                    _add(mult, y + 1, x, 3, 2)
                elif (b & BL) == 0:
                    _add(mult, y, x + 1, 1, 2)
                    _add(mult, y, x + 1, 2, 2)
                else:
                    _add(mult, y, x, 1, 2)
                    _add(mult, y, x, 3, 2)
            elif n == 2:
                if b == (TL | TR):
                    _add(mult, y, x, 3, 2)
                elif b == (BL | BR):
                    _add(mult, y + 1, x, 3, 2)
                elif b == (TL | BL):
                    _add(mult, y, x, 1, 2)
                elif b == (TR | BR):
                    _add(mult, y, x + 1, 1, 2)
    parent = np.arange(2 * n_rows * n_cols)
    # parallel joins first (no extra moves): cut one ring link on each side, add the two crossings
    _parallel_joins(sub, parent, mult)
    # then single facing pairs, crossed there and back
    for y in range(h):
        for x in range(w):
            if not sub[y, x]:
                continue
            for d in (1, 3):
                yy = y + _DY[d]
                xx = x + _DX[d]
                if yy >= h or xx >= w or not sub[yy, xx]:
                    continue
                if yy // 2 == y // 2 and xx // 2 == x // 2:
                    continue
                a = _find(parent, _node(bits[y // 2, x // 2], y, x, n_cols))
                b = _find(parent, _node(bits[yy // 2, xx // 2], yy, xx, n_cols))
                if a != b:
                    parent[a] = b
                    _add(mult, y, x, d, 2)
    # Hierholzer from the start
    total = 0
    for y in range(h):
        for x in range(w):
            for d in range(4):
                total += mult[y, x, d]
    n_edges = total // 2
    stack = np.empty(n_edges + 1, dtype=np.int64)
    out = np.empty(n_edges + 1, dtype=np.int64)
    top = 0
    stack[0] = start_y * w + start_x
    n_out = 0
    while top >= 0:
        v = stack[top]
        y = v // w
        x = v % w
        moved = False
        for d in range(4):
            if mult[y, x, d] > 0:
                mult[y, x, d] -= 1
                mult[y + _DY[d], x + _DX[d], d ^ 1] -= 1
                top += 1
                stack[top] = (y + _DY[d]) * w + x + _DX[d]
                moved = True
                break
        if not moved:
            out[n_out] = v
            n_out += 1
            top -= 1
    return out[:n_out][::-1].copy()


def tour_cells(tour: np.ndarray, sub_cols: int) -> np.ndarray:
    """(L, 2) int64 cell walk (row, col) of a sub-vertex tour (flat indices on a grid `sub_cols`
    wide), consecutive repeats merged: the cells the half-cell footprint passes through in order."""
    tour = np.asarray(tour, dtype=np.int64)
    rows = (tour // sub_cols) // 2
    cols = (tour % sub_cols) // 2
    cells = np.stack([rows, cols], axis=1)
    keep = np.ones(len(cells), dtype=bool)
    keep[1:] = (np.diff(cells, axis=0) != 0).any(axis=1)
    return cells[keep]
