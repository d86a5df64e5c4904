"""Sparse inequality rows A x <= b, built block by block, for the linear programs of the exact
method: the certified bound (`bound.py`, an outer relaxation of the grid model) and the polish
(`polish.py`, inner restrictions of it) share the variable layout of `GridLayout`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix


@dataclass(frozen=True)
class GridLayout:
    """Columns of the grid-model LPs: E_0..E_n, then the cell works w_k, then the cell times
    tau_k (n cells); all per unit effective mass."""

    n: int

    @property
    def ie(self) -> int:
        return 0

    @property
    def iw(self) -> int:
        return self.n + 1

    @property
    def it(self) -> int:
        return 2 * self.n + 1

    @property
    def size(self) -> int:
        return 3 * self.n + 1


class Rows:
    """Inequality rows A x <= b in coordinate form; each `add` appends a block of rows."""

    def __init__(self) -> None:
        self.r, self.c, self.v, self.b = [], [], [], []
        self.count = 0

    def add(self, entries, rhs: np.ndarray, one_row: bool = False) -> None:
        rhs = np.atleast_1d(np.asarray(rhs, dtype=float))
        size = len(rhs)
        for col, val in entries:
            col = np.asarray(col)
            idx = (np.zeros(len(col), dtype=np.int64) if one_row else np.arange(size)) + self.count
            self.r.append(idx)
            self.c.append(col)
            self.v.append(np.broadcast_to(np.asarray(val, dtype=float), col.shape))
        self.b.append(rhs)
        self.count += size

    @classmethod
    def join(cls, parts: list["Rows"]) -> "Rows":
        out = cls()
        for part in parts:
            out.r += [r + out.count for r in part.r]
            out.c += part.c
            out.v += part.v
            out.b += part.b
            out.count += part.count
        return out

    def matrix(self, nv: int):
        a = coo_matrix((np.concatenate(self.v), (np.concatenate(self.r), np.concatenate(self.c))),
                       shape=(self.count, nv)).tocsr()
        return a, np.concatenate(self.b)
