"""The grid cells a straight segment crosses, in order (Amanatides and Woo, "A fast voxel
traversal algorithm for ray tracing", Eurographics 1987), with exact corner passes.

Used by Algorithm 2 (thesis chapter 5, line 6): the Büchi states of a new tree node are
updated for *every* region the edge ``[xi_n, xi_r]`` passes through, in order, not just its
end point; a short edge can clip the corner of a forbidden region between two free ones.

The grid is the workspace's: square cells of side ``cell`` [m], column ``c`` spanning
``[x_org + c cell, x_org + (c + 1) cell)`` and row ``r`` spanning
``[y_org + r cell, y_org + (r + 1) cell)`` (closed at the lower edges, as
`protocol.workspace.Workspace.cell_at`), row 0 at the bottom. World frame, metres.

Walking the segment ``p(s) = p0 + s (p1 - p0)``, ``s in [0, 1]``, the next x line is crossed at
``s = t_max_x`` and the next y line at ``t_max_y``; the earlier one is the next cell. When
both are crossed at the same point (within ``corner_tol`` metres along the segment) the
segment passes through a grid corner: it touches all four cells there, so the step is
reported as one *corner* step into the diagonal cell, and the caller must treat both cells
sharing that corner as crossed (conservatively: the robot's tracker, `Belief` tracking in
`agents.planning.tracking`, does the same when it sees a diagonal move).
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["Crossing", "cell_of_point", "crossed_cells"]


class Crossing(NamedTuple):
    """One step of a traversal: the cell ``(row, col)`` entered, and whether it was entered
    through a corner (diagonally, touching the two cells ``(prev_row, col)`` and
    ``(row, prev_col)`` as well)."""

    row: int
    col: int
    corner: bool


def cell_of_point(x: float, y: float, x_org: float, y_org: float, cell: float) -> tuple[int, int]:
    """``(row, col)`` of the cell containing ``(x, y)`` [m], possibly outside the grid."""
    return (math.floor((y - y_org) / cell), math.floor((x - x_org) / cell))


def crossed_cells(
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    x_org: float,
    y_org: float,
    cell: float,
    corner_tol: float = 1e-9,
) -> list[Crossing]:
    """The cells the segment from ``(x0, y0)`` to ``(x1, y1)`` [m] enters after its start
    cell, in order, ending with the cell of ``(x1, y1)`` (empty when both ends share a cell).
    If rounding ever made the walk miss the end cell (an end point a hair from a grid line),
    the list does not end with it: callers reject such a segment instead of guessing.

    Cells outside the grid are reported like any other (the caller decides); ``corner_tol``
    [m] is how close (along the segment) two line crossings count as one corner pass.
    """
    row, col = cell_of_point(x0, y0, x_org, y_org, cell)
    end_row, end_col = cell_of_point(x1, y1, x_org, y_org, cell)
    if row == end_row and col == end_col:
        return []
    dx, dy = x1 - x0, y1 - y0
    length = math.hypot(dx, dy)
    step_c = 1 if dx > 0 else -1
    step_r = 1 if dy > 0 else -1
    if dx != 0.0:
        next_x = x_org + (col + (1 if dx > 0 else 0)) * cell
        t_max_x = (next_x - x0) / dx
        t_delta_x = cell / abs(dx)
    else:
        t_max_x = t_delta_x = math.inf
    if dy != 0.0:
        next_y = y_org + (row + (1 if dy > 0 else 0)) * cell
        t_max_y = (next_y - y0) / dy
        t_delta_y = cell / abs(dy)
    else:
        t_max_y = t_delta_y = math.inf
    tol = corner_tol / length if length > 0.0 else 0.0
    out: list[Crossing] = []
    # Each step moves one row or column (or both) toward the end cell: this bounds the loop
    # even if rounding makes a crossing time land a hair beyond 1.
    for _ in range(abs(end_row - row) + abs(end_col - col)):
        # Never past the end cell's row or column: an end point exactly on a line the
        # segment reaches moving down or left still lies in the cell above or right of it
        # (cells are closed at their lower edges), so that line is touched, not crossed.
        row_done, col_done = row == end_row, col == end_col
        if not (row_done or col_done) and abs(t_max_x - t_max_y) <= tol:
            col += step_c
            row += step_r
            t_max_x += t_delta_x
            t_max_y += t_delta_y
            out.append(Crossing(row, col, True))
        elif row_done or (not col_done and t_max_x < t_max_y):
            col += step_c
            t_max_x += t_delta_x
            out.append(Crossing(row, col, False))
        else:
            row += step_r
            t_max_y += t_delta_y
            out.append(Crossing(row, col, False))
        if row == end_row and col == end_col:
            return out
    return out
