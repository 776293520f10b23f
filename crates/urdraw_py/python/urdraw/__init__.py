"""urdraw's kinematics for Python: batched FK, all eight IK branches, the nearest solution,
body and spatial Jacobians of Universal Robots arms, over numpy arrays (see ``Model``)."""

from ._urdraw import BRANCHES, Model

__all__ = ["BRANCHES", "Model"]
