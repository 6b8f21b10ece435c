"""apf_record: record every topic (or the named ones) to a rosbag2-compatible MCAP bag."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from apf_bag.bag_writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL,
    DEFAULT_FLUSH_LOG_INTERVAL,
    BagError,
)
from apf_bag.recorder import RecorderNode, prepare_types
from apf_common.argtypes import non_negative_float, positive_float, positive_int
from apf_common.dds import use_discovery_profile
from apf_common.node_main import (
    check_command_line,
    held,
    profiled,
    signals_while_stopping,
    split_ros_args,
    stop_with_launcher,
    wait_for_start,
)
from apf_common.params import ParameterError
from apf_common.ros_args import RosArgsError

RECORDER_NAME = 'apf_recorder'  # RecorderNode's default name
# Wall s without a message after which the stop grace ends early: what was on its way
# when the stop came arrives within milliseconds on one host, and a mission's runner
# stops the recorder after the other nodes have exited.
STOP_QUIET = 0.1
SPIN_SLICE = 0.05  # wall s one spin may block before the stop request is looked at
# Wall s the recorder waits after it wrote messages, so that what comes meanwhile is taken
# in one wake-up (RecorderNode takes everything queued once a message is older than
# BEHIND_NS): a wake-up of the executor (a wait set over every subscription) costs about
# a millisecond in Python, far more than writing a message, and a mission's lockstep
# sends six messages every few milliseconds.
BATCH_PERIOD = 0.02
# Per recorded topic, up to MAX_BATCH_PERIOD: a wake-up's wait set and its catching-up
# look at every topic, so a fleet's recorder (about 15 topics per vehicle) gathers longer.
BATCH_PER_TOPIC = 0.0005
MAX_BATCH_PERIOD = 0.25


def batch_period(topics: int) -> float:
    """Wall s the recorder gathers messages for after a wake-up that wrote some."""
    return min(max(BATCH_PERIOD, BATCH_PER_TOPIC * topics), MAX_BATCH_PERIOD)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='apf_record',
        description=(
            'Record every topic (or the TOPICS named) to an MCAP bag that rosbag2 (ros2 bag), '
            'Foxglove and rosbags read. SIGINT/SIGTERM finish the file; after SIGKILL it is '
            'readable up to its last complete chunk. ROS arguments go after --ros-args.'
        ),
    )
    parser.add_argument('topics', nargs='*', help='topics to record (default: all)')
    parser.add_argument(
        '-o', '--output', help='bag file (default bags/apf_<date>_<time>.mcap); never overwritten'
    )
    parser.add_argument(
        '--compression',
        choices=('zstd', 'lz4', 'none'),
        default='zstd',
        help='chunk compression (default zstd)',
    )
    parser.add_argument(
        '--chunk-size',
        type=positive_int,
        default=DEFAULT_CHUNK_SIZE // 1024,
        metavar='KIB',
        help='chunk size in KiB (default %(default)s)',
    )
    parser.add_argument(
        '--flush-interval',
        type=positive_float,
        default=DEFAULT_FLUSH_INTERVAL,
        metavar='S',
        help='close a chunk at least every S seconds of wall time (default %(default)s s)',
    )
    parser.add_argument(
        '--flush-log-interval',
        type=positive_float,
        default=DEFAULT_FLUSH_LOG_INTERVAL,
        metavar='S',
        help='and every S seconds of log time (sim time with --use-sim-time), so a killed '
        'recorder loses less than S of the recording at any real-time factor '
        '(default %(default)s s)',
    )
    parser.add_argument(
        '--use-sim-time',
        action='store_true',
        help='log time from /clock (same as --ros-args -p use_sim_time:=true)',
    )
    parser.add_argument(
        '--duration',
        type=non_negative_float,
        default=0.0,
        metavar='S',
        help='stop after S wall seconds (default: until SIGINT/SIGTERM)',
    )
    parser.add_argument(
        '--stop-grace',
        type=non_negative_float,
        default=0.5,
        metavar='S',
        help='after SIGINT/SIGTERM, keep receiving for up to S seconds before closing '
        '(default 0.5)',
    )
    parser.add_argument(
        '--stop-quiet',
        type=non_negative_float,
        default=STOP_QUIET,
        metavar='S',
        help='and close as soon as S seconds passed without a message, unless a topic was '
        'found at the stop (then the whole --stop-grace; default %(default)s s)',
    )
    parser.add_argument(
        '--recover',
        metavar='BAG',
        help="do not record: rewrite what verified of BAG (a killed recorder's, or a "
        'damaged one) as a complete bag at --output (default BAG.recovered.mcap)',
    )
    return parser


def recover(source: str, output: str | None) -> int:
    from apf_bag.bag_reader import recover_bag
    from apf_common.untrusted import printable

    target = output or str(Path(source).with_suffix('')) + '.recovered.mcap'
    try:
        bag = recover_bag(source, target)
    except BagError as err:
        print(f'apf_record: {printable(err)}', file=sys.stderr)
        return 2
    if bag.complete:
        state = 'was complete'
    elif bag.damaged:
        state = f'is damaged; the copy holds what verified: {bag.problem}'
    else:
        state = f'was cut short: {bag.problem}'
    print(
        f'{target}: {len(bag.messages)} messages on {len(bag.channels)} topics ({source} {state})'
    )
    return 0


def stop_grace(
    node: RecorderNode, executor: Executor, context: Context, grace: float, quiet: float
) -> float:
    """After the stop request: take what is already on its way (messages queued in the
    readers, latched messages of publishers discovered at the last moment) for up to
    ``grace`` wall seconds, ending once ``quiet`` seconds pass without a message (the
    whole grace when the last look at the graph found a new topic: its latched messages
    come only after matching). Returns the wall seconds it took."""
    started = time.monotonic()
    topics = len(node.recorded_topics)
    node.discover()
    whole = len(node.recorded_topics) > topics
    end = started + grace
    count, last = node.message_count, started
    while context.ok() and node.failed is None:
        now = time.monotonic()
        if now >= end or (not whole and now - last >= quiet):
            break
        executor.spin_once(timeout_sec=min(SPIN_SLICE, max(quiet / 2, 0.005)))
        if node.message_count != count:
            count, last = node.message_count, time.monotonic()
    return time.monotonic() - started


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(own)
    if args.recover:
        return recover(args.recover, args.output)
    try:
        check_command_line(['apf_record', *ros_args], RECORDER_NAME, ())
    except (RosArgsError, ParameterError) as err:
        print(f'apf_record: {err}', file=sys.stderr)
        return 2
    stop_requested: list[int] = []
    own_handlers = _stop_handlers(stop_requested)
    own_handlers()
    stop_with_launcher()
    # Started held by a runner (apf_mission): join the graph only once it says so, with
    # the message types of the graph imported meanwhile.
    if held():
        prepare_types()
        if not wait_for_start(lambda: bool(stop_requested)):
            return 0
    context = rclpy.context.Context()
    try:
        use_discovery_profile()
        rclpy.init(args=['apf_record', *ros_args], context=context)
    except Exception as err:  # what rcl refuses that the check above let through
        print(f'apf_record: bad ROS arguments: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    own_handlers()  # rclpy.init put its own in place
    return _record(args, context, stop_requested)


def _stop_handlers(stop_requested: list[int]) -> Callable[[], None]:
    """What puts the recorder's SIGINT and SIGTERM handlers in place: each appends the
    signal to ``stop_requested`` (the loop then finishes the bag, on either alike), after
    which a SIGTERM ends the process at once."""

    def request_stop(signum: int, _frame: object) -> None:
        stop_requested.append(signum)
        signals_while_stopping()  # a SIGTERM now ends the process at once

    def own_handlers() -> None:
        if stop_requested:
            signals_while_stopping()
            return
        signal.signal(signal.SIGINT, request_stop)
        signal.signal(signal.SIGTERM, request_stop)

    return own_handlers


def _record(args: argparse.Namespace, context: Context, stop_requested: list[int]) -> int:
    """Record until stopped, ``--duration`` or a failure, then finish the bag; returns the
    exit status."""
    node = None
    status = 0
    try:
        overrides = [Parameter('use_sim_time', value=True)] if args.use_sim_time else []
        node = RecorderNode(
            args.output,
            args.topics,
            compression=args.compression,
            chunk_size=args.chunk_size * 1024,
            flush_interval=args.flush_interval,
            flush_log_interval=args.flush_log_interval,
            context=context,
            parameter_overrides=overrides,
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + args.duration if args.duration else None
        with profiled('apf_record'):
            while context.ok() and node.failed is None and not stop_requested:
                before = node.message_count
                executor.spin_once(timeout_sec=SPIN_SLICE)
                if node.message_count != before:
                    # Let the next messages gather: the next wake-up takes them together.
                    time.sleep(batch_period(len(node.recorded_topics)))
                if deadline is not None and time.monotonic() >= deadline:
                    break
        if stop_requested and node.failed is None and args.stop_grace > 0:
            stop_grace(node, executor, context, args.stop_grace, args.stop_quiet)
        if node.failed:
            status = 1
    except BagError as err:
        print(f'apf_record: {err}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            if node.failed:
                print(f'apf_record: {node.failed}', file=sys.stderr)
                status = 1
            node.destroy_node()
        context.try_shutdown()
    return status


if __name__ == '__main__':
    raise SystemExit(main())
