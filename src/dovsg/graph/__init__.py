"""The 3-D scene graph: relation rules, the tree type, full build and local update, queries.

Pure core: numpy and scipy only, no file or model I/O (exports return strings).
"""

from dovsg.graph.build import build_graph, changed_object_ids, update_graph
from dovsg.graph.scene_graph import GraphError, Node, SceneGraph

__all__ = [
    "GraphError",
    "Node",
    "SceneGraph",
    "build_graph",
    "changed_object_ids",
    "update_graph",
]
