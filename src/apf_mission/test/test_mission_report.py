"""The mission report: rotor commands the controller never sends are shown right under the
verdict, and do not change it."""

from pathlib import Path

from apf_mission.mission import MissionResult, format_report
from apf_mission.mission_core import Outcome
from apf_world.scenario import paper_scenario


def result_with(statuses):
    return MissionResult(
        outcome=Outcome.REACHED,
        reason='hovering at the goal (0.050 m off, for 1 s)',
        scenario=paper_scenario(),
        sim_time=19.0,
        wall_time=9.0,
        real_time_factor=9.0,
        final_position=[12.0, 2.4, 1.0],
        goal=[12.02, 2.4, 1.0],
        bag=None,
        bag_finalized=False,
        report_dir=Path('bags/x_report'),
        analysis=None,
        analysis_error=None,
        plots=[],
        plans=[],
        events=[],
        statuses=statuses,
        node_exit_codes={},
    )


def test_saturated_rotor_commands_are_a_warning_under_the_verdict_not_a_new_verdict():
    counts = {'saturated_commands': 0, 'rejected_commands': 0, 'future_commands': 0}
    clean = {'collided': False, **counts}
    result = result_with([clean, {**clean, 'saturated_commands': 3}])
    lines = format_report(result).splitlines()
    assert lines[0].startswith('== mission paper: REACHED')
    assert lines[1].startswith('  WARNING') and '3 beyond the rotor limits' in lines[1]
    summary = result.summary()
    assert summary['outcome'] == 'reached' and summary['exit_code'] == 0
    assert summary['rotor_commands'] == {**counts, 'saturated_commands': 3}
    assert len(summary['warnings']) == 1
    quiet = result_with([clean])
    assert 'WARNING' not in format_report(quiet) and quiet.summary()['warnings'] == []


def test_what_the_bag_lost_is_a_warning_under_the_verdict():
    from dataclasses import replace

    clean = {'collided': False}
    lost = 'messages lost before they reached the recorder: 12 (/quad/odom 12)'
    result = replace(result_with([clean]), messages_lost=lost)
    lines = format_report(result).splitlines()
    assert lines[0].startswith('== mission paper: REACHED')
    assert lines[1] == f'  WARNING                the bag misses {lost}'
    assert result.summary()['messages_lost'] == lost

    # The analysis's own warnings (a gap in the odometry) go there too ...
    gap = '1 gap(s) in the odometry of the flight, the longest 1.88 s after t = 2.02 s'
    analysed = {'warnings': [gap], 'flight_end': 'mission status verdict', 'flight_end_s': 19.0}
    assert replace(result_with([clean]), analysis=analysed).warnings == [gap]
    # ... and a bag that ends before the verdict says so, which a bag without the
    # verdict's status cannot say itself.
    cut = {'flight_end': 'end of the recording', 'flight_end_s': 17.5, 'odometry_period_s': 0.02}
    (note,) = replace(result_with([clean]), analysis=cut).warnings
    assert note.startswith('the bag ends at t = 17.50 s, before the verdict at t = 19.00 s')
    whole = {**cut, 'flight_end_s': 18.98}
    assert replace(result_with([clean]), analysis=whole).warnings == []


def test_the_printer_goes_quiet_when_its_pipe_breaks():
    import contextlib
    import os

    from apf_mission.mission import _Printer

    read, write = os.pipe()
    os.close(read)
    out = open(write, 'w')  # noqa: SIM115 (closed below, where the broken pipe shows again)
    printer = _Printer(out, quiet=False)
    printer.note('the first line')  # EPIPE: SIGPIPE is ignored in Python
    assert printer.quiet
    printer.progress('t 1.00 s', 10.0, force=True)
    printer.end()
    with contextlib.suppress(BrokenPipeError):
        out.close()
