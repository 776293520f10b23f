"""Type stubs for urdraw's Python kinematics."""

from os import PathLike
from typing import Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Floats = npt.NDArray[np.float64]

#: The eight IK branches in slot order: slot k of ``Model.ik``'s solutions is ``BRANCHES[k]``.
BRANCHES: Sequence[str]

class Model:
    """A UR arm: D-H model, joint limits and a TCP."""

    def __init__(
        self,
        name: str = "ur5",
        *,
        file: Optional[Union[str, PathLike[str]]] = None,
        tcp: Optional[ArrayLike] = None,
    ) -> None:
        """``Model("ur5")`` for a built-in model (ur3, ur3e, ur5, ur5e, ur10, ur10e, ur16e, …), or
        ``Model(file="arm.toml")`` for a urdraw model file; ``tcp`` a 4×4 tool0 → TCP matrix."""
    @staticmethod
    def from_dh(
        a: ArrayLike,
        d: ArrayLike,
        alpha: ArrayLike,
        theta_offset: Optional[ArrayLike] = None,
        name: str = "custom",
    ) -> "Model":
        """A model from D-H arrays (m, rad) with the UR family's joint limits."""
    @property
    def name(self) -> str: ...
    @property
    def tcp(self) -> Floats:
        """The TCP in tool0, (4, 4)."""
    def fk(self, q: ArrayLike, frame: str = "base") -> Floats:
        """TCP pose(s) in ``frame`` (base, base_link or table): (6,) → (4, 4), (N, 6) → (N, 4, 4)."""
    def ik(
        self, t: ArrayLike, hint: Optional[ArrayLike] = None, frame: str = "base"
    ) -> Tuple[Floats, npt.NDArray[np.bool_]]:
        """Every solution of (4, 4) or (N, 4, 4) poses: ``(q, valid)``, q (N, 8, 6) rad with
        NaN where a branch has none, valid (N, 8); slot k is branch ``BRANCHES[k]``."""
    def ik_nearest(self, t: ArrayLike, q_near: ArrayLike, frame: str = "base") -> Optional[Floats]:
        """The solution nearest ``q_near`` (2π-aware, within the joint limits): (6,) or None for
        one pose, (N, 6) with NaN rows for N."""
    def jacobian(self, q: ArrayLike, spatial: bool = False) -> Floats:
        """The TCP's body Jacobian (v then ω, in the TCP frame), or the spatial one (in base):
        (6, 6) or (N, 6, 6)."""
    def branch_of(self, q: ArrayLike) -> str:
        """The IK branch of (6,) joints, as ``BRANCHES`` names it."""

def draw_t(
    method: str = "ik",
    start_joints: Optional[ArrayLike] = None,
    end_joints: Optional[ArrayLike] = None,
    lift_mm: float = 20.0,
) -> Tuple[dict, Floats]:
    """The letter T drawn on the built-in simulated UR5 as ``urdraw draw t --method METHOD``
    draws it: ``(record, states)``, the run's record as summary.json's ``runs[0]`` and the
    recorded states (N, 7): t (s), q1..q6 (rad)."""
