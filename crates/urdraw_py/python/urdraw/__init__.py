"""urdraw's kinematics for Python: batched FK, all eight IK branches, the nearest solution,
body and spatial Jacobians of Universal Robots arms, over numpy arrays (see ``Model``), and the
letter T drawn on the built-in simulator (``draw_t``)."""

from ._urdraw import BRANCHES, Model, draw_t

__all__ = ["BRANCHES", "Model", "draw_t"]
