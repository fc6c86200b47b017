"""Navigation: occupancy grid from the memory, goal selection, A*, path following."""

from dovsg.navigation.follower import DriveResult, PathFollower, drive, unicycle_step
from dovsg.navigation.grid import (
    BandRadius,
    NavigationError,
    OccupancyGrid,
    RobotMasks,
    build_grid,
    layered_traversable,
    robot_masks,
    split_profile,
)
from dovsg.navigation.planner import NavGoal, Plan, PlanCosts, astar, plan_path, select_goal

__all__ = [
    "BandRadius",
    "DriveResult",
    "NavGoal",
    "NavigationError",
    "OccupancyGrid",
    "PathFollower",
    "Plan",
    "PlanCosts",
    "RobotMasks",
    "astar",
    "build_grid",
    "drive",
    "layered_traversable",
    "plan_path",
    "robot_masks",
    "select_goal",
    "split_profile",
    "unicycle_step",
]
