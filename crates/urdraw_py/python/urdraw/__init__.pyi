"""Type stubs for urdraw's Python package."""

from os import PathLike
from typing import List, Literal, Optional, Sequence, Tuple, Union, overload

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

def draw(
    strokes: Sequence[ArrayLike],
    method: str = "ik",
    *,
    board: Optional[ArrayLike] = None,
    pen_up_mm: float = 3.0,
    start_joints: Optional[ArrayLike] = None,
    max_points: int = 200_000,
) -> Tuple[dict, Floats]:
    """Strokes in board mm (``(K, 2)`` arrays, as ``paths`` gives them) drawn where they are, in
    the order given, on the built-in simulated UR5 with the pen, as ``urdraw draw`` draws a
    picture's strokes: ``(record, states)`` as ``draw_t``. ``board``: 2 or 3 points in base, m
    (default: the T's start and end pen positions); ``start_joints``: rad (default: the safe IK
    solution above the board origin nearest the T's start)."""

Path = Union[str, PathLike[str]]

@overload
def paths(
    kind: Literal["image"],
    source: Path,
    *,
    size_mm: ArrayLike = (100, 100),
    margin_mm: float = 5.0,
    simplify_mm: float = 0.1,
    merge_mm: float = 0.5,
    every: int = 1,
    board: Optional[ArrayLike] = None,
    pen_up_mm: float = 3.0,
    start_joints: Optional[ArrayLike] = None,
    max_points: int = 200_000,
    max_strokes: int = 20_000,
    threshold: Optional[int] = None,
    canny: Tuple[float, float] = (50.0, 100.0),
    smooth_px: int = 3,
    max_pixels: int = 16_000_000,
    style: Literal["edges", "hatch", "stipple"] = "edges",
    levels: int = 3,
    pitch_mm: float = 0.8,
    blur_px: float = 0.0,
    dots: int = 3000,
) -> List[Floats]: ...
@overload
def paths(
    kind: Literal["svg"],
    source: Path,
    *,
    size_mm: ArrayLike = (100, 100),
    margin_mm: float = 5.0,
    simplify_mm: float = 0.1,
    merge_mm: float = 0.5,
    every: int = 1,
    board: Optional[ArrayLike] = None,
    pen_up_mm: float = 3.0,
    start_joints: Optional[ArrayLike] = None,
    max_points: int = 200_000,
    max_strokes: int = 20_000,
    tolerance_mm: float = 0.1,
    max_segments: int = 200_000,
    pen: Optional[str] = None,
) -> List[Floats]: ...
@overload
def paths(
    kind: Literal["text"],
    source: str,
    *,
    size_mm: ArrayLike = (100, 100),
    margin_mm: float = 5.0,
    simplify_mm: float = 0.1,
    merge_mm: float = 0.5,
    every: int = 1,
    board: Optional[ArrayLike] = None,
    pen_up_mm: float = 3.0,
    start_joints: Optional[ArrayLike] = None,
    max_points: int = 200_000,
    max_strokes: int = 20_000,
    font: Optional[Path] = None,
    height_mm: Optional[float] = None,
    max_glyphs: int = 5_000,
) -> List[Floats]: ...
@overload
def paths(
    kind: Literal["spline"],
    source: ArrayLike,
    *,
    through: bool = False,
    samples: int = 100,
    spacing_mm: Optional[float] = None,
    max_samples: int = 100_000,
) -> List[Floats]: ...
def paths(kind: str, source: object, **options: object) -> List[Floats]:
    """The strokes ``urdraw paths KIND SOURCE --json`` gives, in the same order, as ``(K, 2)``
    arrays in board mm. ``source`` is a file (image: PNG or JPEG; svg), the text, or the
    spline's ``(N, 3)`` control points (base, m; the strokes are then the samples' board x, y
    on the horizontal board through the first). The options are the CLI's flags with ``_``
    for ``-`` (``--spacing`` is ``spacing_mm``), with its defaults, ranges and budgets; the
    pen-up height (3 mm) and the start joints only decide where the ordering starts. Bad input raises ``ValueError`` naming the argument."""
