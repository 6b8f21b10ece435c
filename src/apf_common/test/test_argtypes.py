"""The argparse types of the command-line tools refuse NaN, infinities and out-of-range
numbers with argparse's own error (usage, one error line, exit status 2)."""

import argparse

import pytest

from apf_common.argtypes import float_in, non_negative_float, positive_float, positive_int


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tool')
    p.add_argument('--interval', type=positive_float, default=1.0)
    p.add_argument('--grace', type=non_negative_float, default=0.0)
    p.add_argument('--dt', type=float_in(0.0, 0.1, 's'), default=0.001)
    p.add_argument('--size', type=positive_int, default=1)
    return p


def test_good_numbers_are_read():
    args = parser().parse_args(['--interval', '0.2', '--grace', '0', '--dt', '0.1', '--size', '3'])
    assert (args.interval, args.grace, args.dt, args.size) == (0.2, 0.0, 0.1, 3)


@pytest.mark.parametrize(
    ('argv', 'message'),
    [
        (['--interval', 'nan'], "argument --interval: expected a finite number, got 'nan'"),
        (['--interval', 'inf'], "argument --interval: expected a finite number, got 'inf'"),
        (['--interval', '-1'], "argument --interval: must be a positive number, got '-1'"),
        (['--interval', '0'], "argument --interval: must be a positive number, got '0'"),
        (['--interval', 'soon'], "argument --interval: expected a number, got 'soon'"),
        (['--grace', '-0.5'], "argument --grace: must be a number >= 0, got '-0.5'"),
        (['--grace=-inf'], "argument --grace: expected a finite number, got '-inf'"),
        (['--dt', '0.5'], "argument --dt: must be in (0, 0.1] s, got '0.5'"),
        (['--dt', '0'], "argument --dt: must be in (0, 0.1] s, got '0'"),
        (['--size', '0'], "argument --size: must be a positive integer, got '0'"),
        (['--size', '1.5'], "argument --size: expected an integer, got '1.5'"),
    ],
)
def test_bad_numbers_are_argparse_errors(capsys, argv, message):
    with pytest.raises(SystemExit) as stop:
        parser().parse_args(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == f'tool: error: {message}'
