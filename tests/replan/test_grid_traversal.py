"""The cells a segment crosses (Amanatides-Woo): in order, each really touched by the segment,
consecutive cells adjacent, corners reported as corner steps."""

from __future__ import annotations

from hypothesis import example, given, settings
from hypothesis import strategies as st

from agents.replan.grid_traversal import Crossing, cell_of_point, crossed_cells

X0, Y0, CELL = -2.5, -2.5, 1.0


def _clip(x0, y0, x1, y1, box) -> tuple[float, float] | None:
    """Liang-Barsky: the parameter interval of the segment inside the closed box, or None."""
    lo, hi = 0.0, 1.0
    dx, dy = x1 - x0, y1 - y0
    for p, q in ((-dx, x0 - box[0]), (dx, box[2] - x0), (-dy, y0 - box[1]), (dy, box[3] - y0)):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        r = q / p
        if p < 0.0:
            lo = max(lo, r)
        else:
            hi = min(hi, r)
    return (lo, hi) if lo <= hi + 1e-12 else None


def _box(row: int, col: int) -> tuple[float, float, float, float]:
    return (X0 + col * CELL, Y0 + row * CELL, X0 + (col + 1) * CELL, Y0 + (row + 1) * CELL)


coord = st.floats(-2.4, 3.4, allow_nan=False)


@settings(max_examples=400, deadline=None)
@given(coord, coord, coord, coord)
def test_traversal_is_ordered_adjacent_and_touches_every_cell(x0, y0, x1, y1) -> None:
    steps = crossed_cells(x0, y0, x1, y1, X0, Y0, CELL)
    start = cell_of_point(x0, y0, X0, Y0, CELL)
    end = cell_of_point(x1, y1, X0, Y0, CELL)
    if start == end:
        assert steps == []
        return
    assert (steps[-1].row, steps[-1].col) == end
    prev = start
    last_t = 0.0
    for s in steps:
        dr, dc = abs(s.row - prev[0]), abs(s.col - prev[1])
        if s.corner:
            assert (dr, dc) == (1, 1)
        else:
            assert dr + dc == 1
        interval = _clip(x0, y0, x1, y1, _box(s.row, s.col))
        assert interval is not None, f"cell {s} not touched"
        # Cells come in the order the segment enters them.
        assert interval[0] >= last_t - 1e-9
        last_t = interval[0]
        prev = (s.row, s.col)


@settings(max_examples=300, deadline=None)
@given(coord, coord, coord, coord)
@example(3.061770199764387, 0.0, -1.5, 0.0)  # x0 + (x1 - x0) * 1 rounds past x1's cell
def test_dense_samples_visit_a_subsequence_of_the_traversal(x0, y0, x1, y1) -> None:
    steps = crossed_cells(x0, y0, x1, y1, X0, Y0, CELL)
    prev = cell_of_point(x0, y0, X0, Y0, CELL)
    # A corner step may be seen through either cell sharing the corner (the corner point
    # itself belongs to one of them), then its diagonal cell.
    trace: list[set[tuple[int, int]]] = [{prev}]
    for s in steps:
        if s.corner:
            trace.append({(prev[0], s.col), (s.row, prev[1])})
        trace.append({(s.row, s.col)})
        prev = (s.row, s.col)
    n = 2000
    seen = []
    for k in range(n + 1):
        # the end point itself, not x0 + (x1 - x0) * 1, which rounding may put past it
        px, py = (x1, y1) if k == n else (x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)
        c = cell_of_point(px, py, X0, Y0, CELL)
        if not seen or seen[-1] != c:
            seen.append(c)
    it = iter(trace)
    assert all(any(c in t for t in it) for c in seen), (seen, trace)


def test_the_corner_point_itself_is_in_a_side_cell() -> None:
    # (0, 1) -> (1, 0) passes exactly through (0.5, 0.5), which belongs to the cell above
    # and right of it: one of the two side cells the caller must check.
    steps = crossed_cells(0.0, 1.0, 1.0, 0.0, X0, Y0, CELL)
    assert steps == [Crossing(2, 3, True)]
    assert cell_of_point(0.5, 0.5, X0, Y0, CELL) == (3, 3)


def test_a_segment_through_a_grid_corner_is_one_corner_step() -> None:
    # (-0.5, -0.5) is the corner shared by cells (1, 1), (1, 2), (2, 1) and (2, 2).
    assert crossed_cells(-0.7, -0.7, -0.3, -0.3, X0, Y0, CELL) == [Crossing(2, 2, True)]
    assert crossed_cells(-0.3, -0.3, -0.7, -0.7, X0, Y0, CELL) == [Crossing(1, 1, True)]
    assert crossed_cells(-0.3, -0.7, -0.7, -0.3, X0, Y0, CELL) == [Crossing(2, 1, True)]


def test_a_near_miss_of_a_corner_is_two_edge_steps() -> None:
    steps = crossed_cells(-0.7, -0.69, -0.3, -0.3, X0, Y0, CELL)
    assert [s.corner for s in steps] == [False, False]
    assert (steps[0].row, steps[0].col) == (2, 1)  # crosses y = -0.5 first: the cell above


def test_a_segment_along_a_grid_line_stays_in_the_cells_above_it() -> None:
    # y = -0.5 is the lower edge of row 2: the segment belongs to row 2 (closed lower edges).
    steps = crossed_cells(-1.8, -0.5, 0.7, -0.5, X0, Y0, CELL)
    assert steps == [Crossing(2, 1, False), Crossing(2, 2, False), Crossing(2, 3, False)]


def test_a_long_diagonal_crosses_one_cell_per_row_and_column_line() -> None:
    steps = crossed_cells(-2.3, -2.1, 3.2, 2.2, X0, Y0, CELL)
    assert len(steps) == 9 and not any(s.corner for s in steps)
    assert (steps[-1].row, steps[-1].col) == (4, 5)


def test_an_end_point_on_a_corner_reached_moving_down_stays_in_its_own_cell() -> None:
    # Found by hypothesis: (0, 2) -> (1.5, 1.5) reaches the corner at (1.5, 1.5) at its very
    # end; that point is in the cell above and right of the corner (lower edges are closed),
    # so the walk must end there, not one row below.
    steps = crossed_cells(0.0, 2.0, 1.5, 1.5, X0, Y0, CELL)
    assert steps == [Crossing(4, 3, False), Crossing(4, 4, False)]
    assert cell_of_point(1.5, 1.5, X0, Y0, CELL) == (4, 4)
    # Moving down onto a horizontal line, and left onto a vertical one.
    assert crossed_cells(0.0, 2.0, 1.0, 1.5, X0, Y0, CELL)[-1][:2] == (4, 3)
    assert crossed_cells(1.0, 2.0, -0.5, 1.8, X0, Y0, CELL)[-1][:2] == (4, 2)
