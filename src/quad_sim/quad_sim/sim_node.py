"""quad_sim_node: integrates the quadrotor and publishes /quad/odom and /clock."""

from __future__ import annotations

from rclpy.node import Node

from apf_common.node_main import run_node
from apf_common.params import ParamSpec, declare_parameters

SUMMARY = 'Simulates the quadrotor (eqs. 1-8, Table II); publishes odometry and /clock.'

PARAMS = (
    ParamSpec('physics_step', 0.001, 'fixed RK4 step', min=1e-5, max=0.01, unit='s'),
    ParamSpec('odom_rate', 100.0, 'odometry (and lockstep control) rate', min=1.0, max=1000.0,
              unit='Hz'),
    ParamSpec('real_time_factor', 1.0, 'sim seconds per wall second; 0: as fast as possible',
              min=0.0, max=1000.0),
    ParamSpec('lockstep', False, 'advance a control period only when its command arrived'),
    ParamSpec('vehicle_file', '', 'vehicle parameter YAML; empty: Table II'),
    ParamSpec('scenario_file', '', 'scenario YAML (world); empty: the paper scenario'),
)


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__('quad_sim')
        self.params = declare_parameters(self, PARAMS)
        self.get_logger().info('quad_sim up')


def main(argv: list[str] | None = None) -> int:
    return run_node(SimNode, 'quad_sim_node', SUMMARY, PARAMS, argv)


if __name__ == '__main__':
    raise SystemExit(main())
