"""Workspace grid geometry: region names, boxes, centres, pose -> region, adjacency.

The workspace is a grid of ``rows x cols`` square cells of side ``cell`` [m] (thesis 4.3.1,
6.2). Regions are named ``R1 .. R<rows*cols>`` row-major starting at the bottom-left cell:
``R1`` is the cell with the smallest x and y, ``R2`` is to its right (+x), and ``R<cols+1>``
is above ``R1`` (+y). The world frame has x to the right, y up (counter-clockwise yaw), and
its origin at the centre of the ``origin`` region (thesis 6.2: the centre of R15).

With the thesis' 5 x 6 grid and origin R15, region centres are at x in {-2, ..., 3} m and
y in {-2, ..., 2} m, and the workspace spans x in [-2.5, 3.5], y in [-2.5, 2.5].
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

__all__ = ["Box", "Workspace", "region_name"]

Box = tuple[float, float, float, float]
"""Axis-aligned box ``(xmin, ymin, xmax, ymax)`` in the world frame [m]."""


def region_name(index: int) -> str:
    """Name of the region with 0-based row-major ``index`` (``0 -> "R1"``)."""
    return f"R{index + 1}"


@dataclass(frozen=True)
class Workspace:
    """A rows x cols grid of square regions; see the module docstring for the frame.

    ``blocked`` regions are static obstacles; ``labels`` maps a region to its extra atomic
    propositions (each region is also labelled with its own name).
    """

    rows: int
    cols: int
    cell: float = 1.0
    origin: str = "R1"
    blocked: frozenset[str] = frozenset()
    labels: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    _index: Mapping[str, int] = field(init=False, repr=False, compare=False)
    _x0: float = field(init=False, repr=False, compare=False)
    _y0: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(
                f"grid must have at least one row and column, got {self.rows}x{self.cols}"
            )
        if not self.cell > 0:
            raise ValueError(f"cell must be positive, got {self.cell}")
        index = {region_name(i): i for i in range(self.rows * self.cols)}
        object.__setattr__(self, "_index", MappingProxyType(index))
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))
        object.__setattr__(self, "blocked", frozenset(self.blocked))
        for name in (self.origin, *self.blocked, *self.labels):
            if name not in index:
                raise ValueError(f"unknown region {name!r} (regions are R1..R{len(index)})")
        orow, ocol = divmod(index[self.origin], self.cols)
        # World coordinates of the bottom-left corner of R1.
        object.__setattr__(self, "_x0", -(ocol + 0.5) * self.cell)
        object.__setattr__(self, "_y0", -(orow + 0.5) * self.cell)

    # -- names and indices -------------------------------------------------------------------

    @property
    def regions(self) -> tuple[str, ...]:
        """All region names in row-major order."""
        return tuple(self._index)

    @property
    def free_regions(self) -> tuple[str, ...]:
        """Region names that are not blocked, in row-major order."""
        return tuple(r for r in self._index if r not in self.blocked)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def index(self, name: str) -> int:
        """0-based row-major index of a region; `KeyError` for an unknown name."""
        return self._index[name]

    def cell_of(self, name: str) -> tuple[int, int]:
        """``(row, col)`` of a region, 0-based, row 0 at the bottom."""
        return divmod(self._index[name], self.cols)

    def name_at(self, row: int, col: int) -> str:
        """Region name at 0-based ``(row, col)``."""
        if not (0 <= row < self.rows and 0 <= col < self.cols):
            raise IndexError(f"cell ({row}, {col}) is outside the {self.rows}x{self.cols} grid")
        return region_name(row * self.cols + col)

    def region_labels(self, name: str) -> tuple[str, ...]:
        """Atomic propositions true in a region: its own name, then its declared labels."""
        return (name, *self.labels.get(name, ()))

    # -- geometry ----------------------------------------------------------------------------

    @property
    def bounds(self) -> Box:
        """The whole workspace as ``(xmin, ymin, xmax, ymax)`` [m]."""
        return (
            self._x0,
            self._y0,
            self._x0 + self.cols * self.cell,
            self._y0 + self.rows * self.cell,
        )

    def box(self, name: str) -> Box:
        """Box of a region ``(xmin, ymin, xmax, ymax)`` [m], world frame."""
        row, col = self.cell_of(name)
        x = self._x0 + col * self.cell
        y = self._y0 + row * self.cell
        return (x, y, x + self.cell, y + self.cell)

    def center(self, name: str) -> tuple[float, float]:
        """Centre of a region ``(x, y)`` [m], world frame."""
        row, col = self.cell_of(name)
        return (self._x0 + (col + 0.5) * self.cell, self._y0 + (row + 0.5) * self.cell)

    def centers(self) -> np.ndarray:
        """``(rows*cols, 2)`` array of region centres in row-major order [m]."""
        idx = np.arange(self.rows * self.cols)
        rows, cols = np.divmod(idx, self.cols)
        return np.column_stack(
            (self._x0 + (cols + 0.5) * self.cell, self._y0 + (rows + 0.5) * self.cell)
        )

    def boxes(self) -> np.ndarray:
        """``(rows*cols, 4)`` array of region boxes ``(xmin, ymin, xmax, ymax)`` [m]."""
        c = self.centers()
        h = 0.5 * self.cell
        return np.column_stack((c[:, 0] - h, c[:, 1] - h, c[:, 0] + h, c[:, 1] + h))

    def cell_at(self, x: float, y: float) -> tuple[int, int] | None:
        """``(row, col)`` containing the point, or None outside the workspace.

        Boxes are closed at their lower edges and open at their upper edges, except on the
        workspace's outer upper edges, so each point of the workspace is in exactly one region.
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        col = math.floor((x - self._x0) / self.cell)
        row = math.floor((y - self._y0) / self.cell)
        xmax = self._x0 + self.cols * self.cell
        ymax = self._y0 + self.rows * self.cell
        if col == self.cols and x <= xmax:
            col -= 1
        if row == self.rows and y <= ymax:
            row -= 1
        if 0 <= row < self.rows and 0 <= col < self.cols:
            return (row, col)
        return None

    def region_at(self, x: float, y: float) -> str | None:
        """Name of the region containing world point ``(x, y)`` [m], or None outside."""
        rc = self.cell_at(x, y)
        return None if rc is None else region_name(rc[0] * self.cols + rc[1])

    def neighbours(
        self, name: str, diagonal: bool = False, free_only: bool = True
    ) -> tuple[str, ...]:
        """Regions adjacent to ``name``: 4-connected, or 8-connected with ``diagonal``.

        With ``free_only`` blocked regions are left out.
        """
        row, col = self.cell_of(name)
        steps = [(-1, 0), (0, -1), (0, 1), (1, 0)]
        if diagonal:
            steps += [(-1, -1), (-1, 1), (1, -1), (1, 1)]
        out = []
        for dr, dc in steps:
            r, c = row + dr, col + dc
            if 0 <= r < self.rows and 0 <= c < self.cols:
                other = region_name(r * self.cols + c)
                if not (free_only and other in self.blocked):
                    out.append(other)
        return tuple(sorted(out, key=self._index.__getitem__))

    def adjacent(self, a: str, b: str, diagonal: bool = False) -> bool:
        """Whether two distinct regions share an edge (or a corner, with ``diagonal``)."""
        (ra, ca), (rb, cb) = self.cell_of(a), self.cell_of(b)
        dr, dc = abs(ra - rb), abs(ca - cb)
        if diagonal:
            return max(dr, dc) == 1
        return dr + dc == 1

    def union_box(self, *names: str) -> Box:
        """Bounding box of several regions [m] (e.g. the start and goal of a move)."""
        boxes = [self.box(n) for n in names]
        return (
            min(b[0] for b in boxes),
            min(b[1] for b in boxes),
            max(b[2] for b in boxes),
            max(b[3] for b in boxes),
        )

    def distance_to_box(self, name: str, x: float, y: float) -> float:
        """Euclidean distance [m] from a point to a region's box (0 inside)."""
        xmin, ymin, xmax, ymax = self.box(name)
        dx = max(xmin - x, 0.0, x - xmax)
        dy = max(ymin - y, 0.0, y - ymax)
        return math.hypot(dx, dy)
