"""quad_controller_node: trajectory through /plan, nested PD on /quad/odom, rotor speeds out."""

from __future__ import annotations

from rclpy.node import Node

from apf_common.node_main import run_node
from apf_common.params import ParamSpec, declare_parameters

SUMMARY = 'Designs a trajectory through /plan and flies it with the nested PD loops (eqs. 9-12).'

PARAMS = (
    ParamSpec('control_rate', 100.0, 'control loop rate, in sim time', min=1.0, max=1000.0,
              unit='Hz'),
    ParamSpec('max_speed', 1.0, 'trajectory speed limit', min=0.05, max=20.0, unit='m/s'),
    ParamSpec('max_acceleration', 1.0, 'trajectory acceleration limit', min=0.05, max=20.0,
              unit='m/s^2'),
    ParamSpec('odom_timeout', 0.1, 'odometry older than this engages the failsafe',
              min=0.001, max=10.0, unit='s'),
    ParamSpec('vehicle_file', '', 'vehicle parameter YAML; empty: Table II'),
)


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__('quad_controller')
        self.params = declare_parameters(self, PARAMS)
        self.get_logger().info('quad_controller up')


def main(argv: list[str] | None = None) -> int:
    return run_node(ControllerNode, 'quad_controller_node', SUMMARY, PARAMS, argv)


if __name__ == '__main__':
    raise SystemExit(main())
