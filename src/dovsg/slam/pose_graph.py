"""A keyframe pose graph and its optimisation (Open3D global optimisation, Levenberg-Marquardt)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig


@dataclass(frozen=True)
class Edge:
    """``poses[target] @ transform ~ poses[source]`` with a 6x6 information matrix."""

    source: int
    target: int
    transform: NDArray[np.float64]
    information: NDArray[np.float64]
    loop: bool
    """Loop/local edges may be pruned by the optimiser; odometry edges may not."""


@dataclass
class PoseGraph:
    poses: list[NDArray[np.float64]] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)

    def add_node(self, pose: NDArray[Any]) -> int:
        self.poses.append(np.asarray(pose, dtype=np.float64).copy())
        return len(self.poses) - 1

    def add_edge(self, edge: Edge) -> None:
        n = len(self.poses)
        if not (0 <= edge.source < n and 0 <= edge.target < n) or edge.source == edge.target:
            raise ValueError(f"edge {edge.source}->{edge.target} outside the {n} nodes")
        self.edges.append(edge)

    @property
    def loop_edges(self) -> int:
        return sum(e.loop for e in self.edges)

    def optimise(self, cfg: OdometryConfig) -> NDArray[np.float64]:
        """Optimised (N, 4, 4) poses; node 0 stays fixed."""
        import open3d as o3d

        reg = o3d.pipelines.registration
        graph = reg.PoseGraph()
        for p in self.poses:
            graph.nodes.append(reg.PoseGraphNode(p))
        for e in self.edges:
            # Open3D's edge maps the source node frame into the target node frame
            graph.edges.append(
                reg.PoseGraphEdge(e.source, e.target, e.transform, e.information, uncertain=e.loop)
            )
        option = reg.GlobalOptimizationOption(
            max_correspondence_distance=cfg.graph_max_correspondence_m,
            edge_prune_threshold=cfg.graph_edge_prune,
            reference_node=0,
        )
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            reg.global_optimization(
                graph,
                reg.GlobalOptimizationLevenbergMarquardt(),
                reg.GlobalOptimizationConvergenceCriteria(),
                option,
            )
        return np.array([np.asarray(n.pose) for n in graph.nodes])
