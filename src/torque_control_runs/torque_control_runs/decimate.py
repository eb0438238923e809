"""Bounded series for plots (ROS-free): every `stride`-th sample of a stream of any length.

When more than 2 * `points` samples are kept, every other one is dropped and the stride
doubles, so memory stays flat in the stream's length while the kept samples stay evenly
spaced (every 2^k-th of the stream). Exact figures (max, RMS) are not taken from here.
"""

from __future__ import annotations

import numpy as np

PLOT_POINTS = 5000  # samples kept per series at least (a plot is ~1000 pixels wide)


class Decimated:
    def __init__(self, points: int = PLOT_POINTS):
        self.points = points
        self.stride = 1
        self.seen = 0
        self.rows: list = []

    def due(self) -> bool:
        """The next row is kept (a row costly to build is built only then)."""
        return self.seen % self.stride == 0

    def skip(self) -> None:
        """A row that would not be kept, not built."""
        self.seen += 1

    def append(self, row) -> None:
        if self.seen % self.stride == 0:
            self.rows.append(row)
            if len(self.rows) > 2 * self.points:
                del self.rows[1::2]
                self.stride *= 2
        self.seen += 1

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, i: int, width: int | None = None) -> np.ndarray:
        """Field i of every kept row as an array ((K,) or (K, width))."""
        values = np.array([row[i] for row in self.rows], dtype=float)
        return values.reshape(len(self.rows), width) if width is not None else values
