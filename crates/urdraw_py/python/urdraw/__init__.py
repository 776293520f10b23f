"""urdraw for Python: the kinematics of Universal Robots arms over numpy arrays (``Model``:
batched FK, all eight IK branches, the nearest solution, body and spatial Jacobians), the
stroke pipeline (``paths``: a picture, an SVG, text or a spline → strokes in board mm, as
``urdraw paths`` gives them) and simulated runs (``draw_t``, ``draw``: the run record and the
states, as ``urdraw draw`` writes them)."""

from ._urdraw import BRANCHES, Model, draw, draw_t, paths

__all__ = ["BRANCHES", "Model", "draw", "draw_t", "paths"]
