"""What a rendered world tells the backend of its robots before they move: each agent's odometry frame
from the robots' start poses, and the camera mount.

The frontend starts at the camera's mount pose, so an agent's odometry frame is its robot's base frame
at the start: the spawn pose of the world config (first waypoint, initial heading), known before the
run as Gazebo's spawn poses are. `backend.anchoring: known_initial_poses` ties the agents' frames
together with these; the map evaluation places the global frame (agent 0's) in the world with them.
"""

import numpy as np

from simulator.errors import ConfigError
from simulator.slam.backend import RobotGeometry
from simulator.slam.backend_config import Anchoring
from simulator.system.config import SystemSpec
from simulator.world.config import WorldConfig
from simulator.world.geometry import mount_transform, planar_pose
from simulator.world.robot import start_pose


def odom_poses_in_world(world: WorldConfig) -> list[np.ndarray]:
    """world_T_odom (4x4) of every agent, in agent order."""
    return [planar_pose(*start_pose(robot)) for robot in world.robots]


def known_odometry_frames(scenario: SystemSpec) -> dict[int, np.ndarray] | None:
    """agent -> T_global_odom (global = agent 0's odometry frame) if the backend anchors by known initial
    poses, else None."""
    if scenario.backend.anchoring is not Anchoring.KNOWN_INITIAL_POSES:
        return None
    if scenario.world is None or scenario.source != "world":
        raise ConfigError(
            f"{scenario.name}: backend.anchoring known_initial_poses needs source: world (the robots' start poses)"
        )
    frames = odom_poses_in_world(scenario.world)
    global_T_world = np.linalg.inv(frames[0])
    return {agent: global_T_world @ frame for agent, frame in enumerate(frames)}


def robot_geometry(scenario: SystemSpec) -> RobotGeometry:
    """The backend's known robot geometry: the camera mount of a rendered world's ground robots (the same
    for every agent, like a robot's URDF) and, with `anchoring: known_initial_poses`, the odometry frames."""
    frames = known_odometry_frames(scenario)
    if scenario.world is None or scenario.source != "world":
        return RobotGeometry(frames)
    m = scenario.world.camera.mount
    return RobotGeometry(frames, mount_transform(m.height_m, m.forward_m, m.pitch_deg))
