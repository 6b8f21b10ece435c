"""What the simulator node publishes of each vehicle's state, beyond the paper
(docs/simulator.md, 'Odometry as a sensor'): the sensed odometry on ``quad/odom``, the truth
on ``quad/odom_truth`` when the two differ, and the wind on ``world/wind``.

:class:`VehicleSensing` is one vehicle's sensor and the odometry it hands out in the
period now (the same messages again when the period is republished).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from nav_msgs.msg import Odometry

from apf_common.contracts.replan_sync import SyncFollower
from apf_common.params import ParameterError
from apf_world.odometry import OdometrySettings
from quad_model.rotation import quaternion_from_rotation, rotation_entries
from quad_sim.odometry_sensor import (
    OdometryError,
    OdometrySensor,
    SensedOdometry,
    odometry_covariance,
)
from quad_sim.sim_messages import fill_odometry, stamp_time
from quad_sim.sim_params import ODOMETRY_PARAMS


def _parameter_name(key: str) -> str:
    return next(name for name, k, *_ in ODOMETRY_PARAMS if k == key)


class VehicleSensing:
    """One vehicle's odometry sensor at the node's odometry ``period`` (s), its ``stream``
    the vehicle's index; ``odom`` is its ``quad/odom`` message (frames set) and ``truth``
    the ``quad/odom_truth`` one (None: a perfect sensor, the odometry is the truth).

    ``awaited_ns``: the stamp of the last odometry handed out, which the vehicle's command
    answers in lockstep; ``handed``: whether odometry went out in the period now."""

    def __init__(
        self, settings: OdometrySettings, period: float, stream: int, odom: Odometry
    ) -> None:
        try:
            self.sensor = OdometrySensor(settings, period, stream)
        except OdometryError as err:
            key = str(err).split(':', 1)[0].removeprefix('odometry.')
            raise ParameterError(
                f"{err} (the scenario's odometry.{key} or parameter {_parameter_name(key)})"
            ) from None
        self.perfect = settings.perfect
        self.odom = odom
        self.truth: Odometry | None = None
        if not self.perfect:
            pose, twist = odometry_covariance(settings)
            odom.pose.covariance = pose
            odom.twist.covariance = twist
            self.truth = Odometry()
            self.truth.header.frame_id = odom.header.frame_id
            self.truth.child_frame_id = odom.child_frame_id
        self.awaited_ns = 0
        self.handed = False

    def input_pending(self, follower: SyncFollower | None) -> bool:
        """Replan sync: the awaited check's input, the first odometry stamped at or after
        it, is not out yet (late, at the sensor's rate, lost): the periods up to it must
        not wait for the planner's answer, which needs it."""
        if self.perfect or follower is None or not follower.started:
            return False
        return follower.expected_ns is not None and self.awaited_ns < follower.expected_ns

    def sense(self, stamp_ns: int, state: Sequence[float]) -> None:
        """The period at ``stamp_ns`` with the true state vector: the messages filled."""
        if self.perfect:  # the truth as today, to the bit
            fill_odometry(self.odom, stamp_ns, state)
            self.awaited_ns, self.handed = stamp_ns, True
            return
        fill_odometry(self.truth, stamp_ns, state)
        x, y, z, vx, vy, vz, qx, qy, qz, qw, p, q, r = state[:13]
        rotation = np.array(rotation_entries(qx, qy, qz, qw)).reshape(3, 3)
        sample = self.sensor.sense(
            stamp_ns * 1e-9, np.array([x, y, z]), np.array([vx, vy, vz]), rotation,
            np.array([p, q, r]),
        )  # fmt: skip
        self.handed = sample is not None
        if sample is not None:
            self.awaited_ns = round(sample.stamp * 1e9)
            fill_sensed_odometry(self.odom, self.awaited_ns, sample)


def fill_sensed_odometry(odom: Odometry, stamp_ns: int, sample: SensedOdometry) -> Odometry:
    """A measurement as ``nav_msgs/Odometry``: stamped when measured, the twist in
    base_link by the measured attitude (as a consumer turns it back into the world)."""
    stamp_time(stamp_ns, odom.header.stamp)
    pose = odom.pose.pose
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in sample.position)
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion_from_rotation(sample.rotation))
    body = sample.rotation.T @ sample.velocity
    twist = odom.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in body)
    twist.angular.x, twist.angular.y, twist.angular.z = (float(v) for v in sample.body_rates)
    return odom


def sensed_settings_line(settings: OdometrySettings) -> str:
    """The start-up log's words for a sensor that is not perfect."""
    s = settings
    rate = 'every period' if s.rate == 0.0 else f'{s.rate:g} Hz'
    return (
        f'odometry sensor (beyond the paper): noise {s.position_noise:g} m, '
        f'{s.velocity_noise:g} m/s, {s.attitude_noise:g} rad, {s.rate_noise:g} rad/s; delay '
        f'{s.delay:g} s, {rate}, drop {s.drop:g}, seed {s.seed}; the truth on quad/odom_truth'
    )
