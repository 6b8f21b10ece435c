"""Several nodes of one executable in one process: a fleet's vehicles' nodes of one role
(every vehicle's controller, say) on one executor, one DDS participant.

A node executable given ``--node NAMESPACE [NAME:=VALUE ...]`` once per vehicle, before
``--ros-args``, creates one node per ``--node`` in that namespace, each with the same
name as a node run alone (``/uav1/quad_controller``, ``/uav2/quad_controller``), so the
graph, its topics and a bag look as they do with a process per node. The ROS arguments
(``-p``, ``--params-file``) apply to every hosted node as they would to each node alone
(a file section ``/uav1/quad_controller`` to that one only); the ``NAME:=VALUE`` rules
after a ``--node`` are that node's own and win over them, as ``parameter_overrides``
given to :class:`rclpy.node.Node` win over the command line (docs/interfaces.md,
'Several nodes in one process').
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from apf_common.ros_args import RosArgsError, _param_rule
from apf_common.safe_yaml import excerpt

NODE_OPTION = '--node'
_NAMESPACE = re.compile(r'(?:/[A-Za-z_][A-Za-z0-9_]*)+')


@dataclass(frozen=True)
class HostedNode:
    """One node of a process that hosts several: its namespace (``/uav1``) and its own
    parameter values (name -> value, typed as rcl types a ``-p`` value)."""

    namespace: str
    params: dict[str, Any] = field(default_factory=dict)

    def source(self) -> str:
        return f'{NODE_OPTION} {self.namespace}'


def parse_hosted(own: Sequence[str]) -> tuple[list[str], list[HostedNode]]:
    """(the program's other own arguments, the hosted nodes) of its own arguments; raises
    :class:`RosArgsError` naming a malformed or repeated ``--node``."""
    rest: list[str] = []
    hosted: list[HostedNode] = []
    args = list(own)
    i = 0
    while i < len(args):
        arg = args[i]
        i += 1
        if arg != NODE_OPTION:
            if hosted and ':=' in arg:
                rule = _param_rule(hosted[-1].source(), arg)
                hosted[-1].params.update(rule.params)
            else:
                rest.append(arg)
            continue
        if i >= len(args) or not _NAMESPACE.fullmatch(args[i]):
            shown = excerpt(args[i]) if i < len(args) else 'nothing'
            raise RosArgsError(
                f'{NODE_OPTION} needs a namespace after it (/NAME, letters, digits and _), '
                f'not {shown}'
            )
        namespace = args[i]
        i += 1
        if any(h.namespace == namespace for h in hosted):
            raise RosArgsError(f'{NODE_OPTION} {namespace} given twice: one node per namespace')
        hosted.append(HostedNode(namespace))
    return rest, hosted
