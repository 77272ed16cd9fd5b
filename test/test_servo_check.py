"""The joint servos' gains (joint PD, NAC's inner servo) are refused where the robot chatters."""

import numpy as np
import pytest

from adept_common.robot import HOME_Q
from adept_nac.admittance import AdmittanceController, default_gains
from adept_nac.control import ControlConfigError, DEFAULT_PD, default_pd_gains, ServoCheck
from assembly_rigs.closed_loop import ClosedLoop

DT = 1e-3
J3_MASS_KG = 18.0        # the plant's moving mass on J3, its reflected rotor included


def j3_velocity_under(kd3: float, steps: int = 1000) -> np.ndarray:
    """J3's velocity in the joint PD with this kd on J3, stepping 5 mm down from home.

    The gains go into the PD directly, past the check, to see what the robot does with them.
    """
    loop = ClosedLoop(mode='pd', gains=default_gains(), q0=HOME_Q)
    try:
        kd = list(DEFAULT_PD['kd'])
        kd[2] = kd3
        loop.cycle.pd.gains = default_pd_gains(kd=kd)
        loop.cycle.push_joint_target(loop.now_ns, np.array(HOME_Q) + [0.0, 0.0, 0.005, 0.0])
        velocity = []
        for _ in range(steps):
            loop.cycle_step()
            velocity.append(loop.world.arm_state().velocity[2])
        return np.array(velocity)
    finally:
        loop.close()


@pytest.mark.closed_loop
@pytest.mark.parametrize('fraction', [0.9, 1.1])
def test_the_pd_gains_are_refused_exactly_where_the_robot_chatters(model, fraction):
    # One axis of mass m under a servo computed before each step: kd dt / m passes 2 at
    # kd = 2 m / dt, 36 000 N s/m on J3 (the plant's own figure, not the check's).
    kd3 = fraction * 2.0 * J3_MASS_KG / DT
    steps = np.diff(j3_velocity_under(kd3)[-200:])
    check = ServoCheck(model, DT)
    kd = list(DEFAULT_PD['kd'])
    kd[2] = kd3
    if fraction < 1.0:
        assert np.abs(steps).max() < 2e-3                  # settled
        check.check(DEFAULT_PD['kp'], kd)
    else:
        # The velocity flips sign every step, growing until the motor's limit holds it.
        assert np.abs(steps).max() > 5e-3
        assert np.mean(np.sign(steps[1:]) != np.sign(steps[:-1])) > 0.9
        with pytest.raises(ControlConfigError, match=r'kp and kd make the joint servo diverge '
                                                     r'at 1 ms cycles .* too high on joint3 '
                                                     r'\(kd 39600 above 3\.56e\+04\)'):
            check.check(DEFAULT_PD['kp'], kd)


@pytest.mark.unit
def test_the_servo_check_names_the_joint_and_takes_the_coupled_arm(model, ident):
    check = ServoCheck(model, DT)
    check.check(DEFAULT_PD['kp'], DEFAULT_PD['kd'])
    kp = list(DEFAULT_PD['kp'])
    kp[3] = 1e5
    with pytest.raises(ControlConfigError, match=r'too high on joint4 \(kp 100000 above'):
        check.check(kp, DEFAULT_PD['kd'])
    # J2 alone has 2.1 kg m^2 (a 4200 bound), but with the arm stretched the shoulder gives
    # way: J2's apparent inertia there is 0.41, and 900 diverges.
    kd = list(DEFAULT_PD['kd'])
    kd[1] = 900.0
    radius, elbow = check.radius(DEFAULT_PD['kp'], kd)
    assert radius > 1.0 and elbow == 0.0
    with pytest.raises(ControlConfigError, match=r'elbow at 0\.00 rad\): too high on joint2'):
        check.check(DEFAULT_PD['kp'], kd)
    kd[1] = 700.0
    check.check(DEFAULT_PD['kp'], kd)
    # NAC's inner servo, under its own parameter names, at construction and at a change.
    with pytest.raises(ControlConfigError, match=r'nac_kp and nac_kv make the joint servo '
                                                 r'diverge .* joint3 \(nac_kv 50000 above'):
        AdmittanceController(model, ident, default_gains(nac_kv=[390.0, 160.0, 5e4, 2.0]),
                             dt_s=DT)
    controller = AdmittanceController(model, ident, default_gains(), dt_s=DT)
    with pytest.raises(ControlConfigError, match='nac_kp and nac_kv'):
        controller.check_gains(default_gains(nac_kp=[6000.0, 3000.0, 40000.0, 1e5]))
