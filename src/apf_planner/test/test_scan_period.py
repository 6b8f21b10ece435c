"""The planner's one line when the scans' period is not the scenario's sensing.rate."""

from apf_planner.sensing_link import scan_period_mismatch

PERIOD_NS = 100_000_000  # sensing.rate 10 Hz


def test_scans_of_the_scenario_s_period_or_silent_on_theirs_give_no_line():
    assert scan_period_mismatch(0.1, PERIOD_NS) is None
    assert scan_period_mismatch(0.1 + 5e-10, PERIOD_NS) is None  # float rounding of 1/rate
    assert scan_period_mismatch(0.0, PERIOD_NS) is None  # a scan that does not say
    assert scan_period_mismatch(float('nan'), PERIOD_NS) is None


def test_scans_of_another_period_name_both_and_the_fix_in_one_line():
    line = scan_period_mismatch(0.05, PERIOD_NS)
    assert line is not None and '\n' not in line
    assert 'every 0.05 s' in line and 'every 0.1 s' in line and 'lidar_rate' in line
    assert scan_period_mismatch(0.2, PERIOD_NS) is not None
