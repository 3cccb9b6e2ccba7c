"""The values a problem is evaluated at and returns: a configuration's ``State``, the stacked
hard ``Constraints``, and the ``Binding`` of a term to the frames it reads."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Self

import numpy as np
import scipy.sparse as sp

from energies.terms import Term


@dataclass(frozen=True)
class State:
    """Poses and surface parameters of one configuration.

    ``rotations (P + 1, 3, 3)`` and ``translations (P + 1, 3)`` hold every part's
    ``world_from_part`` in part order, then the world frame (identity) last;
    ``uv (U, 2)`` holds the sliding surface parameters, ``parameters (Q,)`` every
    parameter of the parts with shapes, free or fixed (mm, radians).
    """

    rotations: np.ndarray
    translations: np.ndarray
    uv: np.ndarray
    parameters: np.ndarray


@dataclass(frozen=True)
class Constraints:
    """Hard constraints at a state: ``equality = 0`` and ``inequality >= 0``, with Jacobians
    (``None`` where only the values were asked for)."""

    equality: np.ndarray  # (n_eq,)
    equality_jacobian: sp.csr_matrix  # (n_eq, n)
    inequality: np.ndarray  # (n_ineq,)
    inequality_jacobian: sp.csr_matrix  # (n_ineq, n)

    @classmethod
    def none(cls, size: int) -> Self:
        """No constraints on ``size`` unknowns."""
        empty = sp.csr_matrix((0, size))
        return cls(np.zeros(0), empty, np.zeros(0), empty)


@dataclass
class Binding:
    """One term added to the problem: which parts and parameters its instances read."""

    term: Term
    sides: list[int | np.ndarray]  # per side: one frame for every instance, or (m,) frames
    uv_blocks: list[np.ndarray]  # per uv side: (m,) indices into State.uv
    sqrt_weight: np.ndarray  # (m, 1)
    hard: bool
    label: str
    order: np.ndarray  # (m,) keys by which rows are stacked
