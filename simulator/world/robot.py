"""TurtleBot-like differential-drive kinematics following waypoints: turn in place, then drive.

At each waypoint the robot stops, turns on the spot towards the next one, then drives straight with a
small heading correction. Speeds follow trapezoidal profiles: linear and angular speed are capped by
their limits, change no faster than their accelerations, and ramp down in time to stop on the target
(v <= sqrt(2 a d), w <= sqrt(2 alpha |e|)). The unicycle model is integrated at `SUBSTEPS` steps per
camera frame and sampled at the frame times, so poses are exact functions of the config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simulator.world.config import RobotConfig

SUBSTEPS = 10  # integration steps per camera frame
POSITION_TOL_M = 0.02  # a waypoint counts as reached within this distance
ALIGN_TOL_RAD = math.radians(2.0)  # drive only when the heading error is below this
HEADING_GAIN = 2.0  # [1/s] heading correction while driving


@dataclass(frozen=True)
class PlanarTrajectory:
    """Base poses (x, y, yaw) at the frame times, and how many times the path was completed."""

    times_s: np.ndarray  # (N,) from 0
    xy_yaw: np.ndarray  # (N, 3) [m, m, rad]
    laps: int  # completed passes over the waypoint list

    def __len__(self) -> int:
        return len(self.times_s)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _toward(value: float, target: float, max_step: float) -> float:
    return value + max(-max_step, min(max_step, target - value))


def start_pose(robot: RobotConfig) -> tuple[float, float, float]:
    """Where the robot is placed (x [m], y [m], yaw [rad]): its first waypoint, facing `start_yaw_deg` or
    the second waypoint. Like a Gazebo spawn pose, it is known before anything moves."""
    (x, y), (x1, y1) = (tuple(map(float, w)) for w in robot.waypoints_m[:2])
    yaw = math.radians(robot.start_yaw_deg) if robot.start_yaw_deg is not None else math.atan2(y1 - y, x1 - x)
    return x, y, yaw


def simulate(robot: RobotConfig, n_frames: int, rate_hz: float) -> PlanarTrajectory:
    """Poses of the robot at frames 0..n_frames-1 (frame k at time k / rate_hz)."""
    wps = [tuple(map(float, w)) for w in robot.waypoints_m]
    v_max, a_max = robot.speed_mps, robot.accel_mps2
    w_max, alpha = math.radians(robot.turn_rate_dps), math.radians(robot.turn_accel_dps2)
    dt = 1.0 / (rate_hz * SUBSTEPS)

    x, y, yaw = start_pose(robot)
    v = w = 0.0
    target, laps, done = 1, 0, False
    out = np.empty((n_frames, 3))
    for k in range(n_frames):
        out[k] = (x, y, yaw)
        for _ in range(SUBSTEPS):
            if done:
                v = w = 0.0
                break
            tx, ty = wps[target]
            if math.hypot(tx - x, ty - y) < POSITION_TOL_M:
                target += 1
                if target == len(wps):
                    laps += 1
                    target = 0
                    done = not robot.loop
                    if target == 0 and math.dist(wps[0], wps[-1]) < POSITION_TOL_M:
                        target = 1  # a closed path lists its start twice
                if done:
                    v = w = 0.0
                    break
                tx, ty = wps[target]
            dist = math.hypot(tx - x, ty - y)
            err = _wrap(math.atan2(ty - y, tx - x) - yaw)
            if abs(err) > ALIGN_TOL_RAD:
                v_des = 0.0  # brake, then turn in place
                w_des = math.copysign(min(w_max, math.sqrt(2.0 * alpha * abs(err)), abs(err) / dt), err)
            else:
                v_des = min(v_max, math.sqrt(2.0 * a_max * max(0.0, dist - 0.9 * POSITION_TOL_M)))
                w_des = max(-w_max, min(w_max, HEADING_GAIN * err))
            v = _toward(v, v_des, a_max * dt)
            w = _toward(w, w_des, alpha * dt)
            yaw = _wrap(yaw + w * dt)
            x += v * math.cos(yaw) * dt
            y += v * math.sin(yaw) * dt
    times = np.arange(n_frames) / rate_hz
    return PlanarTrajectory(times, out, laps)
