"""The map frame, and the one conversion between grid indices and metres.

Frame `map` (also the exported ROS frame): x east, y north, metres, origin at the south-west corner
of the grid. Cell (row, col) of an R-row grid with cells of `size_m` metres: row 0 is the north
edge, so its centre is

    x = (col + 0.5) * size_m,    y = (R - row - 0.5) * size_m.

The same holds for any regular raster laid over the map (a height field's samples: R its rows of
samples, size_m its spacing), and for a window of one (R the window's rows, indices relative to its
top-left).
"""

from __future__ import annotations

import numpy as np


def centre_m(rows, cols, n_rows: int, size_m: float):
    """(x, y) metres in the map frame of the centres of cells (rows, cols) of an `n_rows`-row grid
    of `size_m`-metre cells; scalars give floats, arrays give arrays of their broadcast shape."""
    if np.ndim(rows) == 0 and np.ndim(cols) == 0:
        return (float(cols) + 0.5) * size_m, (n_rows - float(rows) - 0.5) * size_m
    return (np.asarray(cols) + 0.5) * size_m, (n_rows - np.asarray(rows) - 0.5) * size_m


def cell_at(x, y, n_rows: int, size_m: float):
    """(row, col) of the cell of an `n_rows`-row grid of `size_m`-metre cells that contains the map
    point (x, y) metres (a point on a boundary belongs to the cell east / south of it); indices may
    fall outside the grid for points outside it."""
    col = np.floor(np.asarray(x, dtype=np.float64) / size_m).astype(np.int64)
    row = n_rows - 1 - np.floor(np.asarray(y, dtype=np.float64) / size_m).astype(np.int64)
    if np.ndim(row) == 0:
        return int(row), int(col)
    return row, col
