"""Admittance laws: gain validation, bumpless mode switch, force override, safety clamps."""

import math
import re

import numpy as np
import pytest

from adept_nac.admittance import (AdmittanceController, AdmittanceGains, ForceOverride,
                                  MODES)
from adept_nac.control import ControlConfigError

pytestmark = pytest.mark.unit

Q = np.array([0.3, math.pi / 2, -0.1, 0.2])
GOOD = dict(k_vir=[2000.0, 2000.0, 3000.0, 5.0], b_vir=[150.0, 150.0, 370.0, 0.4],
            kp=[6000.0, 3000.0, 40000.0, 120.0], kv=[390.0, 160.0, 1700.0, 2.0],
            max_distance=[0.05, 0.05, 0.05, 0.5], max_wrench=[100.0, 100.0, 150.0, 4.0])


@pytest.mark.parametrize('change, message', [
    ({'k_vir': [2000.0, -1.0, 3000.0, 5.0]}, 'k_vir must be positive definite'),
    ({'k_vir': [1.0] * 5}, re.escape('k_vir needs 4 (diagonal) or 16 (4x4) values, got 5')),
    ({'b_vir': list(np.array([[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
                    .ravel())}, 'b_vir must be symmetric'),
    ({'b_vir': [1.0, 1.0, -0.1, 1.0]}, 'b_vir must be positive semidefinite'),
    ({'kp': [1.0, 1.0, float('inf'), 1.0]}, 'kp must be finite'),
    ({'max_wrench': [1.0, 1.0, 0.0, 1.0]}, 'max_wrench must be positive'),
    ({'max_model_speed': [0.03, -0.03, 0.0, 0.0]}, 'max_model_speed must be >= 0'),
    ({'max_model_speed': [0.03, 0.03, 0.0]}, 'max_model_speed needs 4 values'),
])
def test_bad_gains_are_refused(change, message):
    with pytest.raises(ControlConfigError, match=message):
        AdmittanceGains.create(**{**GOOD, **change})


def make(model, ident, mode='nac', **change):
    return AdmittanceController(model, ident, AdmittanceGains.create(**{**GOOD, **change}),
                                dt_s=1e-3, mode=mode)


def test_unknown_mode_is_refused(model, ident):
    with pytest.raises(ControlConfigError, match="one of nac, nac_original, ifc; got 'pid'"):
        make(model, ident, mode='pid')
    assert MODES == ('nac', 'nac_original', 'ifc')


def test_mode_switch_puts_the_model_on_the_robot(model, ident):
    controller = make(model, ident)
    controller.reset(Q)
    target = model.forward_kinematics(Q) + np.array([0.01, 0, 0, 0])
    for _ in range(50):
        controller.update(Q, np.zeros(4), target, np.zeros(4), np.zeros(4),
                          ForceOverride.none())
    assert not np.allclose(controller.theta, Q)
    q_now = Q + 0.001
    controller.set_mode('nac_original', q_now)
    np.testing.assert_array_equal(controller.theta, q_now)
    np.testing.assert_array_equal(controller.omega, np.zeros(4))


def test_force_override_replaces_the_spring_on_its_axis(model, ident):
    controller = make(model, ident)
    controller.reset(Q)
    pose = model.forward_kinematics(Q)
    override = ForceOverride(np.array([False, False, True, False]), np.array([0, 0, -20.0, 0]))
    _, _, info = controller.update(Q, np.zeros(4), pose + np.array([0, 0, -0.01, 0]),
                                   np.zeros(4), np.zeros(4), override)
    assert info.f_vir[2] == pytest.approx(-20.0)       # not K * 10 mm = -30 N


def test_safety_clamps_distance_and_wrench(model, ident):
    controller = make(model, ident, max_distance=[0.01, 0.05, 0.05, 0.5],
                      max_wrench=[15.0, 100.0, 150.0, 4.0])
    controller.reset(Q)
    far = model.forward_kinematics(Q) + np.array([0.2, 0, 0, 0])
    _, _, info = controller.update(Q, np.zeros(4), far, np.zeros(4), np.zeros(4),
                                   ForceOverride.none())
    assert info.distance_clamped and info.wrench_clamped
    assert info.f_vir[0] == pytest.approx(15.0)        # 2000 N/m * 10 mm clamped to 15 N


@pytest.mark.parametrize('cap', [0.0, 0.03])
def test_the_model_speed_cap_holds_a_released_pull_to_its_speed(model, ident, cap):
    """The attractor 20 mm off, the model held by the environment, then let go (seed 7014).

    With no cap (0, the default) the model runs through the stored pull at several times
    the 30 mm/s; capped, its task speed stays at 30 mm/s along y and it still arrives.
    """
    controller = make(model, ident, max_distance=[0.02, 0.02, 0.05, 0.5],
                      max_wrench=[40.0, 40.0, 150.0, 4.0], max_model_speed=[cap, cap, 0, 0])
    controller.reset(Q)
    pose = model.forward_kinematics(Q)
    target = pose + np.array([0.0, 0.02, 0.0, 0.0])
    held = np.array([0.0, -40.0, 0.0, 0.0])          # the rim's push balances the pull
    for _ in range(200):
        controller.update(Q, np.zeros(4), target, np.zeros(4), held, ForceOverride.none())
    assert np.abs(model.jacobian(controller.theta) @ controller.omega).max() < 0.005
    fastest = 0.0
    for _ in range(1500):
        controller.update(Q, np.zeros(4), target, np.zeros(4), np.zeros(4),
                          ForceOverride.none())
        speed = model.jacobian(controller.theta) @ controller.omega
        fastest = max(fastest, abs(float(speed[1])))
    reached = model.forward_kinematics(controller.theta)[1] - pose[1]
    if cap:
        assert fastest <= cap + 1e-9
    else:
        assert fastest > 2 * 0.03
    assert reached == pytest.approx(0.02, abs=0.002)


def reach_pull(model, q):
    """An attractor 0.3 m beyond the reach, along the radius through the tip at q."""
    pose = model.forward_kinematics(q)
    outward = pose[:2] / np.hypot(*pose[:2])
    far = pose.copy()
    far[:2] = outward * (model.l1_m + model.l2_m + 0.3)
    return far, np.array([*(0.05 * outward), 0.0, 0.0])


@pytest.mark.parametrize('q2', [0.0, 1e-9, 1e-6])
def test_a_robot_at_the_stretched_arm_gets_a_finite_bounded_command(model, ident, q2):
    # At q2 = 0 the Jacobian is singular: a moving attractor's joint velocity was a
    # LinAlgError there, and 1 / sin q2 beside it (J4's viscous feed-forward 2548 at 1e-6).
    q = np.array([0.3, q2, -0.1, 0.2])
    far, velocity = reach_pull(model, q)
    for mode in ('nac', 'nac_original'):
        controller = make(model, ident, mode=mode, max_model_speed=[0.03, 0.03, 0.0, 0.0])
        controller.reset(q)
        for _ in range(20):
            tau, friction_ff, _ = controller.update(q, np.zeros(4), far, velocity,
                                                    np.zeros(4), ForceOverride.none())
            assert np.all(np.isfinite(tau)) and np.all(np.isfinite(controller.theta))
            assert np.all(np.abs(friction_ff) <= np.asarray(ident.coulomb_friction) + 1e-12)


def test_the_model_stops_short_of_the_stretched_arm_on_its_side(model, ident):
    from adept_nac.admittance import ELBOW_MIN_RAD
    for sign in (1.0, -1.0):
        q = np.array([0.3, sign * 0.3, -0.1, 0.2])
        far, velocity = reach_pull(model, q)
        controller = make(model, ident)
        controller.reset(q)
        limited = []
        for _ in range(3000):               # the robot held where it is: the model runs
            _, _, info = controller.update(q, np.zeros(4), far, velocity, np.zeros(4),
                                           ForceOverride.none())
            limited.append(info.model_limited)
            assert sign * controller.theta[1] >= ELBOW_MIN_RAD - 1e-12
        assert controller.theta[1] == pytest.approx(sign * ELBOW_MIN_RAD)
        assert controller.omega[1] == 0.0 and limited[-1] and not limited[0]


def test_the_model_stops_at_the_joint_limits_and_is_not_pushed_back_from_beyond(model, ident):
    q = np.array([0.3, math.pi / 2, -0.01, 0.2])
    above = model.forward_kinematics(q) + np.array([0.0, 0.0, 0.1, 0.0])   # J3 tops at 0
    controller = make(model, ident)
    controller.reset(q)
    for _ in range(2000):
        controller.update(q, np.zeros(4), above, np.zeros(4), np.zeros(4),
                          ForceOverride.none())
    assert controller.theta[2] == model.upper[2] and controller.omega[2] == 0.0
    inside = np.array([0.3, 0.01, -0.1, 0.2])          # reset within the elbow bound
    far, velocity = reach_pull(model, inside)
    controller.reset(inside)
    for _ in range(500):
        _, _, info = controller.update(inside, np.zeros(4), far, velocity, np.zeros(4),
                                       ForceOverride.none())
        assert controller.theta[1] >= 0.01 - 1e-12     # not further in, not pushed out
    assert info.model_limited


def registered_settings():
    """Every registered assembly's gains, for each controller and strategy it offers, with
    its stiffness parameters at their defaults and, one at a time, at their highest."""
    from dataclasses import fields

    from adept_common import registry
    for name in registry.names():
        spec = registry.assembly(name)
        meta = {f.name: f.metadata for f in fields(spec.params)}
        stiff = [field for field, m in meta.items()
                 if 'stiffness' in field and m.get('high') is not None]
        for controller in meta.get('controller', {}).get('choices') or ('nac',):
            for strategy in meta.get('strategy', {}).get('choices') or (None,):
                values = {'controller': controller}
                if strategy is not None:
                    values['strategy'] = strategy
                for changed in [{}] + [{field: meta[field]['high']} for field in stiff]:
                    chosen = {**values, **changed}
                    yield f'{name} {chosen}', spec.controller_settings(
                        spec.create_params(**chosen))


def test_every_registered_assemblys_gains_integrate_stably(model, ident):
    from adept_nac.admittance import DEFAULT_ADMITTANCE, default_gains
    from adept_nac.control import DEFAULT_PD
    controller = make(model, ident)
    seen = 0
    for label, settings in registered_settings():
        gains = default_gains(**{k: v for k, v in settings.items() if k in DEFAULT_ADMITTANCE})
        radius, _ = controller.integration_radius(gains)
        assert radius <= 1.0, (label, radius)
        # The inner servo's and the joint PD's loops on the robot (ServoCheck).
        values = {**DEFAULT_PD, **settings}
        for servo in ((gains.kp, gains.kv), (values['kp'], values['kd'])):
            radius, _ = controller.servo_check.radius(*servo)
            assert radius <= 1.0, (label, servo, radius)
        seen += 1
    assert seen >= 20


def settle_yaw(model, ident, b_yaw):
    """The model alone (robot held) pulled 0.1 rad in yaw: the last 0.2 s of its yaw wrench."""
    controller = make(model, ident)
    damped = [150.0, 150.0, 370.0, b_yaw]
    controller.gains = AdmittanceGains.create(**{**GOOD, 'b_vir': damped})
    controller.reset(Q)
    target = model.forward_kinematics(Q) + np.array([0.0, 0.0, 0.0, 0.1])
    wrench = []
    for _ in range(1500):
        _, _, info = controller.update(Q, np.zeros(4), target, np.zeros(4), np.zeros(4),
                                       ForceOverride.none())
        wrench.append(info.f_vir[3])
    return np.array(wrench[-200:]), controller


@pytest.mark.parametrize('b_yaw', [14.0, 17.0])
def test_gains_are_refused_exactly_where_the_model_chatters(model, ident, b_yaw):
    # The yaw's apparent inertia is J4's 0.008 kg m^2: b dt / m passes 2 near b = 16.
    from adept_nac.control import ControlConfigError
    wrench, controller = settle_yaw(model, ident, b_yaw)
    if b_yaw < 15.9:
        assert np.ptp(wrench) < 1e-3                       # settled
        controller.check_gains(controller.gains)
    else:
        assert np.ptp(wrench) > 1.9 * GOOD['max_wrench'][3]    # +-max_wrench every cycle
        with pytest.raises(ControlConfigError, match=r'too high on yaw \(b_vir 17 above 15\.'):
            controller.check_gains(controller.gains)


def test_unstable_gains_are_refused_with_the_axis_and_its_limit(model, ident):
    from adept_nac.control import ControlConfigError
    with pytest.raises(ControlConfigError, match=r'diverge at 1 ms cycles .* too high on x '
                                                 r'\(k_vir 2e\+08 above'):
        make(model, ident, k_vir=[2e8, 2000.0, 3000.0, 5.0])
    coupled = np.diag([1.5e7, 1.5e7, 3000.0, 5.0])      # each below x's and y's 2.4e7
    coupled[0, 1] = coupled[1, 0] = 1.4e7
    with pytest.raises(ControlConfigError, match='off-diagonal terms couple the axes'):
        make(model, ident, k_vir=list(coupled.ravel()))
    controller = make(model, ident)
    with pytest.raises(ControlConfigError, match='yaw'):
        controller.check_gains(AdmittanceGains.create(**{**GOOD, 'b_vir': [150.0, 150.0,
                                                                           370.0, 20.0]}))
