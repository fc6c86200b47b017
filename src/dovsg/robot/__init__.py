"""The robot side of dovsg: the Robot protocol, its description file and a dummy robot.

``protocol`` is what the task executor talks to; ``description`` reads the robot description
(formats.md); ``base_motion`` is the unicycle base's motion and odometry-drift model (pure);
``dummy`` is an in-memory robot for unit tests. The simulated robot is
:class:`dovsg.sim.sim_robot.SimRobot` (it needs PyBullet).
"""

from dovsg.robot.base_motion import Waypoint
from dovsg.robot.description import RobotDescription, RobotDescriptionError, load_description
from dovsg.robot.protocol import Collision, MotionResult, Observation, Robot, RobotError

__all__ = [
    "Collision",
    "MotionResult",
    "Observation",
    "Robot",
    "RobotDescription",
    "RobotDescriptionError",
    "RobotError",
    "Waypoint",
    "load_description",
]
