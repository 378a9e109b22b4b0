"""The one cell <-> metre conversion (semcov.core.frames), against centres worked out by hand."""

import numpy as np
import pytest

from semcov.core.frames import cell_at, centre_m
from semcov.core.grid import SemanticGrid


@pytest.mark.parametrize("rc, xy", [((0, 0), (1.0, 5.0)), ((2, 0), (1.0, 1.0)), ((0, 3), (7.0, 5.0)), ((1, 2), (5.0, 3.0))])
def test_centres_of_a_3_row_grid_of_2_m_cells(rc, xy):
    # row 0 is the north edge: its centres are 1 m below the top (3 rows x 2 m = 6 m) -> y = 5
    assert centre_m(*rc, 3, 2.0) == pytest.approx(xy)
    assert cell_at(*xy, 3, 2.0) == rc


def test_points_on_a_boundary_belong_to_the_cell_east_and_south():
    assert cell_at(2.0, 3.0, 3, 2.0) == (1, 1)  # x = 2 starts column 1; y = 3 is inside row 1 (y in [2, 4))
    assert cell_at(1.999, 4.0, 3, 2.0) == (0, 0)  # y = 4 is the top of row 1, so the bottom of row 0
    assert cell_at(-0.1, 5.0, 3, 2.0) == (0, -1)  # outside the grid: an index outside it


def test_arrays_round_trip_and_match_the_grid():
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(0, 40, 200), rng.integers(0, 25, 200)
    x, y = centre_m(rows, cols, 40, 0.5)
    r, c = cell_at(x, y, 40, 0.5)
    assert (r == rows).all() and (c == cols).all()
    grid = SemanticGrid(np.zeros((40, 25), dtype=np.int64), cell_size_m=0.5)
    assert np.array_equal(grid.cell_center_m(rows, cols), np.stack([x, y], axis=-1))
