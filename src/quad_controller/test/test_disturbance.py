"""Disturbance rejection (beyond the paper): a hovering vehicle in a steady wind, with the
simulator's aerodynamics on, keeps the offset the physics predicts under the paper's pure
PD and returns to its setpoint with the integral or the observer; the integral's
anti-windup; the settings' refusals."""

import math

import numpy as np
import pytest

from apf_world.scenario import ScenarioError, parse_scenario
from quad_controller.closed_loop import fly
from quad_controller.control import NestedPDController
from quad_controller.disturbance import (
    FROM_SCENARIO,
    DisturbanceRejection,
    DisturbanceSettings,
    chosen_settings,
)
from quad_controller.flight import FlightController
from quad_controller.trajectory import ReferencePoint
from quad_model.vehicle import VehicleParams
from quad_sim.aerodynamics import HUMMINGBIRD, AeroDynamics
from quad_sim.dynamics import QuadrotorDynamics

PARAMS = VehicleParams()
WIND = 6.0  # m/s along x
SETPOINT = np.array([0.0, 0.0, 1.0])


def hover_in_wind(rejection: str, seconds: float = 40.0, **gains):
    """Hold SETPOINT for ``seconds`` in the steady wind, from hover at rest there."""
    controller = NestedPDController(PARAMS, disturbance=DisturbanceSettings(rejection, **gains))
    flight = FlightController(PARAMS, controller=controller)
    dynamics = AeroDynamics(PARAMS, HUMMINGBIRD, (WIND, 0.0, 0.0))
    state = dynamics.hover_state(SETPOINT)
    _, log = fly(flight, dynamics, state, seconds, control_period=0.02)
    return log


def predicted_pd_offset() -> float:
    """The downwind offset of eq. 11's PD at rest in the wind: the drag at the wind's
    speed (rotor drag of the four rotors at the hover speed, k_d w_H V each, and the
    parasitic drag c_Dx V^2) balanced by the position gain, ``F / (m kp)``."""
    drag = 4.0 * HUMMINGBIRD.rotor_drag * PARAMS.hover_rotor_speed * WIND
    drag += HUMMINGBIRD.parasitic_drag[0] * WIND**2
    kp = 1.0  # Table II
    return drag / (PARAMS.mass * kp)


def test_the_paper_pd_keeps_the_offset_the_drag_predicts():
    log = hover_in_wind('none')
    settled = log.position[log.time >= 30.0] - SETPOINT
    predicted = predicted_pd_offset()  # 1.99 m
    # Within 3 %: the tilt that holds the vehicle turns a little of the airspeed out of
    # the rotor plane and asks a little more thrust (measured 0.7 % less than predicted).
    assert settled[:, 0].mean() == pytest.approx(predicted, rel=0.03)
    assert np.ptp(settled[:, 0]) < 0.01  # steady, not drifting
    assert np.abs(settled[:, 1]).max() < 1e-3


@pytest.mark.parametrize(('rejection', 'bound'), [('integral', 0.005), ('observer', 0.025)])
def test_with_rejection_the_vehicle_returns_to_its_setpoint(rejection, bound):
    """After 30 s in the wind: the integral takes the offset out to within 5 mm; the
    observer to within 2.5 cm (what is left is eq. 12's small-angle law at the 0.19 rad
    tilt the wind asks for: measured 1.7 cm)."""
    log = hover_in_wind(rejection)
    settled = log.position[log.time >= 30.0] - SETPOINT
    assert np.linalg.norm(settled, axis=1).max() < bound
    assert predicted_pd_offset() > 50 * bound  # the PD's offset, for scale


def test_the_paper_pd_is_unchanged_bit_for_bit():
    """``none`` adds nothing: the same rotor speeds as a controller made without it."""
    dynamics = QuadrotorDynamics(PARAMS)
    state = dynamics.hover_state([0.0, 0.0, 1.0])
    ref = ReferencePoint.hold(0.0, np.array([0.4, -0.3, 1.2]), 0.0)
    plain, none = (
        NestedPDController(PARAMS),
        NestedPDController(PARAMS, disturbance=DisturbanceSettings('none')),
    )
    for k in range(300):
        a = plain.compute(ref, state.position, state.velocity, state.rotation, state.body_rates)
        b = none.compute(ref, state.position, state.velocity, state.rotation, state.body_rates,
                         0.01 * k)  # fmt: skip
        assert np.array_equal(a.rotor_speeds, b.rotor_speeds)
        state = dynamics.step(state, a.rotor_speeds, 0.001, 10)


class WindingIntegral(DisturbanceRejection):
    """The integral without conditional integration: it integrates through saturation."""

    def applied(self, thrust: float, saturated: np.ndarray) -> None:
        super().applied(thrust, np.zeros(3))


def step_response(rejection: str, distance: float = 6.0, winding: bool = False):
    """A raw ``distance`` m step of the reference in x (no trajectory): the horizontal
    command sits at the tilt limit for about a second."""
    controller = NestedPDController(PARAMS, disturbance=DisturbanceSettings(rejection))
    if winding:
        controller.disturbance = WindingIntegral(
            DisturbanceSettings(rejection), PARAMS.mass, PARAMS.gravity
        )
    dynamics = QuadrotorDynamics(PARAMS)
    state = dynamics.hover_state([0.0, 0.0, 1.0])
    ref = ReferencePoint.hold(0.0, np.array([distance, 0.0, 1.0]), 0.0)
    trace, integral, saturated = [], [], []
    for k in range(1500):  # 30 s at 50 Hz
        out = controller.compute(ref, state.position, state.velocity, state.rotation,
                                 state.body_rates, 0.02 * k)  # fmt: skip
        limit = 0.999 * PARAMS.gravity * math.tan(0.35)
        saturated.append(math.hypot(*out.acceleration_cmd[:2]) >= limit)
        state = dynamics.step(state, out.rotor_speeds, 0.001, 20)
        trace.append(state.position[0])
        integral.append(controller.disturbance.integral[0])
    return np.array(trace), np.array(integral), np.array(saturated)


def test_saturation_does_not_wind_up_the_integral():
    """Measured: overshoot 1.57 m with the PD alone (kp = kd = 1 and the tilt limit),
    2.82 m with the integral, 4.89 m with the same integral integrating through the
    saturation."""
    pd_trace, _, _ = step_response('none')
    trace, integral, saturated = step_response('integral')
    wound, wound_integral, _ = step_response('integral', winding=True)
    settings = DisturbanceSettings('integral')
    assert saturated.sum() > 20  # the command was at the tilt limit for more than 0.4 s
    # Nothing integrated while saturated (the steps after each saturated one) ...
    after = np.flatnonzero(saturated[:-1]) + 1
    assert np.array_equal(integral[after], integral[after - 1])
    # ... and clamped at every step.
    assert np.abs(settings.integral_gain * integral).max() <= settings.limit + 1e-12
    assert wound_integral.max() > 2.0 * integral.max()
    # Recovery: far less overshoot than the wound-up integral's, within 1.5 m of the PD's
    # own, and settled to 2 cm.
    overshoot = trace.max() - 6.0
    assert overshoot < 0.65 * (wound.max() - 6.0)
    assert overshoot < pd_trace.max() - 6.0 + 1.5
    assert np.abs(trace[-250:] - 6.0).max() < 0.02


def test_the_integral_stays_within_its_clamp_whatever_the_error():
    rejection = DisturbanceRejection(DisturbanceSettings('integral', limit=2.0), 1.0, 9.81)
    rotation = np.eye(3)
    for k in range(2000):
        out = rejection.correction(0.02 * k, np.array([50.0, -50.0, 5.0]), np.zeros(3), rotation)
        assert np.all(np.abs(out) <= 2.0 + 1e-12)
    assert np.allclose(np.abs(out), 2.0)
    # Saturated on +x: the +x error no longer integrates, the others do.
    rejection.reset()
    rejection.correction(0.0, np.zeros(3), np.zeros(3), rotation)
    rejection.applied(9.81, np.array([1.0, 0.0, 0.0]))
    rejection.correction(0.1, np.array([1.0, 1.0, -1.0]), np.zeros(3), rotation)
    assert rejection.integral[0] == 0.0
    assert rejection.integral[1] == pytest.approx(0.1)
    assert rejection.integral[2] == pytest.approx(-0.1)


def test_a_gap_in_the_odometry_restarts_the_estimate():
    rejection = DisturbanceRejection(DisturbanceSettings('observer'), 1.0, 9.81)
    rotation = np.eye(3)
    for k in range(200):  # a vehicle pushed at -2 m/s^2 in x: its velocity falls
        rejection.correction(0.02 * k, np.zeros(3), np.array([-0.04 * k, 0.0, 0.0]), rotation)
    assert rejection.estimate[0] == pytest.approx(-2.0, abs=0.05)
    rejection.correction(0.02 * 200 + 1.0, np.zeros(3), np.zeros(3), rotation)
    assert np.all(rejection.estimate == 0.0)


@pytest.mark.parametrize(
    ('settings', 'message'),
    [
        (DisturbanceSettings('pid'), 'expected one of none, integral, observer'),
        (DisturbanceSettings('integral', integral_gain=-1.0), 'disturbance_integral_gain'),
        (DisturbanceSettings('observer', observer_bandwidth=0.0), 'observer_bandwidth'),
        (DisturbanceSettings('observer', limit=math.nan), 'disturbance_limit'),
    ],
)
def test_bad_settings_are_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        settings.validated()


def test_the_scenario_s_key_chooses_unless_the_parameter_says_otherwise():
    raw = {'name': 'windy', 'field': {'size': [14, 6]}, 'start': [1, 1], 'goal': [12, 4]}
    assert parse_scenario(raw).controller.disturbance_rejection == 'none'
    windy = parse_scenario({**raw, 'controller': {'disturbance_rejection': 'observer'}})
    given = windy.controller.disturbance_rejection
    assert given == 'observer'
    assert chosen_settings(FROM_SCENARIO, given).rejection == 'observer'
    assert chosen_settings(FROM_SCENARIO, None).rejection == 'none'
    assert chosen_settings('integral', given, integral_gain=0.2).integral_gain == 0.2
    assert chosen_settings('none', given).rejection == 'none'
    with pytest.raises(ScenarioError, match=r'controller\.disturbance_rejection: expected one of'):
        parse_scenario({**raw, 'controller': {'disturbance_rejection': 'pid'}})
