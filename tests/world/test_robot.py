import math

import numpy as np
import pytest

from simulator.world.config import RobotConfig
from simulator.world.robot import POSITION_TOL_M, simulate

RATE_HZ = 10.0


def test_limits_respected_and_waypoints_visited():
    robot = RobotConfig(waypoints_m=[(0.0, 0.0), (2.0, 0.0), (2.0, 1.5), (0.0, 1.5)], speed_mps=0.4, turn_rate_dps=45.0)
    traj = simulate(robot, 600, RATE_HZ)
    xy, yaw = traj.xy_yaw[:, :2], np.unwrap(traj.xy_yaw[:, 2])
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert step.max() <= robot.speed_mps / RATE_HZ + 1e-9
    assert np.abs(np.diff(yaw)).max() <= math.radians(robot.turn_rate_dps) / RATE_HZ + 1e-9
    for wp in robot.waypoints_m:
        assert np.linalg.norm(xy - wp, axis=1).min() < POSITION_TOL_M + robot.speed_mps / RATE_HZ
    assert traj.laps >= 1  # looped back to the start at least once in 60 s
    # turn in place: whenever the heading changes fast, the robot (nearly) stands still
    turning = np.abs(np.diff(yaw)) > math.radians(1.0)
    assert step[turning].max() < 0.01


def test_stays_on_the_legs():
    robot = RobotConfig(waypoints_m=[(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], loop=False)
    traj = simulate(robot, 400, RATE_HZ)
    xy = traj.xy_yaw[:, :2]
    on_first = xy[:, 0] < 2.95
    assert np.abs(xy[on_first, 1]).max() < 0.01
    assert np.allclose(xy[-1], (3.0, 3.0), atol=POSITION_TOL_M)  # stopped at the last waypoint
    assert np.allclose(xy[-20:], xy[-1])


def test_start_pose_and_determinism():
    robot = RobotConfig(waypoints_m=[(1.0, 2.0), (1.0, 5.0)], start_yaw_deg=180.0)
    a, b = simulate(robot, 100, RATE_HZ), simulate(robot, 100, RATE_HZ)
    assert np.array_equal(a.xy_yaw, b.xy_yaw)
    assert a.xy_yaw[0] == pytest.approx((1.0, 2.0, math.pi))
    assert a.times_s[1] == pytest.approx(0.1)
