"""The simulator world (extra ``sim``): procedural homes in PyBullet with ground truth.

``rooms`` generates a :class:`~dovsg.sim.spec.WorldSpec` from a seed, ``world`` builds it in a
headless PyBullet client, ``scan`` renders hand-held scans into native scan folders,
``gt_graph`` reads the ground-truth scene graph from the simulator state, ``changes`` applies
the paper's three kinds of scene change, ``trials`` generates long-term two-task trials and
``show`` draws a run. PyBullet is imported only when a world is built.
"""

from dovsg.sim.rooms import ROOM_TYPES
from dovsg.sim.spec import SimError, WorldSpec

__all__ = ["ROOM_TYPES", "SimError", "WorldSpec"]
