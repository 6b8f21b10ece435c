"""apf_planner_node: plans with the APF field and publishes nav_msgs/Path on /plan."""

from __future__ import annotations

from rclpy.node import Node

from apf_common.node_main import run_node
from apf_common.params import ParamSpec, declare_parameters
from apf_planner.scenario import PLANNER_METHODS

SUMMARY = 'Plans a path with the APF field and the Verlet local-minimum escape; publishes /plan.'

PARAMS = (
    ParamSpec('scenario_file', '', 'scenario YAML; empty: the embedded paper scenario'),
    ParamSpec('method', 'verlet', 'path generation method', choices=PLANNER_METHODS),
    ParamSpec('frame_id', 'map', 'frame of the published path'),
    ParamSpec('attractive_gain', -1.0, 'AFC; negative: the scenario value', min=-1.0, max=100.0),
    ParamSpec('sensing_range', 0.0, 'obstacles farther are unknown; 0: all known up front',
              min=0.0, max=100.0, unit='m'),
    ParamSpec('replan_period', 0.5, 'how often moving/sensed obstacles are checked',
              min=0.01, max=60.0, unit='s'),
)


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__('apf_planner')
        self.params = declare_parameters(self, PARAMS)
        self.get_logger().info(f'apf_planner up (method {self.params["method"]})')


def main(argv: list[str] | None = None) -> int:
    return run_node(PlannerNode, 'apf_planner_node', SUMMARY, PARAMS, argv)


if __name__ == '__main__':
    raise SystemExit(main())
