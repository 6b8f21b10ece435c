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
