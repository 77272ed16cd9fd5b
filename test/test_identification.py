"""Robot identification (thesis ch. 3): the pure analysis, the raw mode, the hand, the CLI."""

from dataclasses import replace
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import yaml

from adept_common.resources import share_file
from adept_nac import identification as ic
from adept_nac.admittance import default_gains
from adept_nac.control import (ControlConfigError, corrected_output, default_pd_gains,
                               motor_correction, RawSettings)
from adept_nac.cycle import ControllerCycle
from adept_sim.hand import Hand, HandError
from assembly_rigs import identify

pytestmark = pytest.mark.unit


# --- the analysis on synthetic data -----------------------------------------------------------
def test_split_both_ways_is_half_sum_and_half_difference():
    assert ic.split_both_ways(63.0, 39.0) == (51.0, 12.0)
    assert ic.split_both_ways(-5.0, -5.0) == (-5.0, 0.0)


def test_the_sine_fit_and_eq_3_3_7_recover_inertia_and_viscous_exactly():
    omega = 2 * math.pi * 3.0
    t = np.arange(0.0, 2.0, 1e-3)
    position = 0.02 * np.sin(omega * t + 0.4) + 0.3 + 0.001 * t
    velocity = 0.02 * omega * np.cos(omega * t + 0.4)
    accel = -0.02 * omega ** 2 * np.sin(omega * t + 0.4)
    torque = 2.1 * accel + 0.7 * velocity + 4.0
    fit_x = ic.fit_sine(t, position, omega)
    assert fit_x.amplitude == pytest.approx(0.02, rel=1e-9)
    inertia, viscous = ic.inertia_from_fits(fit_x, ic.fit_sine(t, torque, omega))
    assert inertia == pytest.approx(2.1, rel=1e-6)
    assert viscous == pytest.approx(0.7, rel=1e-6)


def sweep_samples(speed, effort, *, n=1500, moving=True, actuator=2, windup=0.0):
    """A sweep at constant speed with a constant command on one actuator."""
    t = np.arange(n) * 1e-3
    psi_dot = np.zeros((n, 4))
    if moving:
        psi_dot[100:-100, actuator] = speed
    psi = np.cumsum(psi_dot, axis=0) * 1e-3
    command = np.zeros((n, 4))
    command[:, actuator] = effort + windup * psi[:, actuator]
    return ic.Samples(t, psi, psi_dot, command)


def test_friction_sweeps_give_coulomb_viscous_and_load(ident):
    """Motor 3: up = load + friction, down = load - friction (commands read x 1/0.75)."""
    coulomb, viscous, load = 12.0, 40.0, 51.0
    data = {}
    for v in ic.SWEEP_SPEEDS[2]:
        friction = coulomb + viscous * v
        data[f'sweep/{v:g}/+'] = sweep_samples(v, 0.75 * (load + friction))
        data[f'sweep/{v:g}/-'] = sweep_samples(-v, 0.75 * (load - friction))
    result = ic.analyse_friction(2, data, ident)
    assert result.coulomb == pytest.approx(coulomb, rel=1e-9)
    assert result.viscous == pytest.approx(viscous, rel=1e-9)
    assert result.load == pytest.approx(load, rel=1e-9)
    assert result.position_slope == pytest.approx(0.0, abs=1e-9)


def test_a_position_dependent_load_shows_as_the_slope_and_not_as_friction(ident):
    """J2's belt wind-up (thesis 3.2): effort = k q + f sgn(v); motor 2 has a 2 N m dead band."""
    data = {}
    for v in ic.SWEEP_SPEEDS[1]:
        data[f'sweep/{v:g}/+'] = sweep_samples(v, 2.0 + 4.5, actuator=1, windup=0.2)
        data[f'sweep/{v:g}/-'] = sweep_samples(-v, -2.0 - 4.5, actuator=1, windup=0.2)
    result = ic.analyse_friction(1, data, ident)
    assert result.position_slope == pytest.approx(0.2, rel=1e-6)
    # Each way the sweep covers different positions, so its mean load differs; the friction,
    # half the difference at equal speeds, carries only that offset's half.
    assert result.coulomb == pytest.approx(4.5, abs=0.2 * 0.5)


def test_a_sweep_that_does_not_move_names_the_joint_and_the_speed(ident):
    data = {'sweep/0.01/+': sweep_samples(0.01, 40.0, moving=False),
            'sweep/0.01/-': sweep_samples(-0.01, 30.0)}
    with pytest.raises(ic.IdentificationError, match='motor3 friction sweep at 0.01'):
        ic.analyse_friction(2, data, ident)
    with pytest.raises(ic.IdentificationError, match='motor2 friction: no data'):
        ic.analyse_friction(1, {}, ident)


def motor_rows(curve, levels, *, gravity=0.0, friction=1.0):
    """(command, mean sensed, friction, +, -) rows for a motor curve output = curve(c)."""
    return [(c, curve(c) - gravity, friction, curve(c) - gravity - friction,
             curve(c) - gravity + friction) for c in levels]


def test_motor_fits_find_dead_band_gain_offset_and_saturation(ident):
    def dead(d):
        return lambda c: math.copysign(max(abs(c) - d, 0.0), c)
    r1 = ic.fit_motor(0, motor_rows(dead(3.0), ic.MOTOR_LEVELS[0]))
    assert r1.dead_band == pytest.approx(3.0) and r1.gain == pytest.approx(1.0)
    # A load at the pose (motor 2's belt wind-up) is the power-off level's, not a dead band.
    r2 = ic.fit_motor(1, motor_rows(dead(2.0), ic.MOTOR_LEVELS[1], gravity=-0.31))
    assert r2.dead_band == pytest.approx(2.0) and r2.gravity == pytest.approx(-0.31)
    # Motor 3's amplifier offset (powered levels only): the intercept, not a wrong gain.
    r3 = ic.fit_motor(2, motor_rows(lambda c: c / 0.75 - 2.5 if c else 0.0,
                                    ic.MOTOR_LEVELS[2], gravity=51.0))
    assert r3.gain == pytest.approx(1 / 0.75) and r3.gravity == pytest.approx(51.0)
    assert r3.offset == pytest.approx(-2.5)
    assert all(type(getattr(r, f)) is float for r in (r1, r2, r3)
               for f in ('gravity', 'gain', 'dead_band', 'offset', 'saturation'))

    def motor4(c):
        m = abs(c)
        out = 2 * m if m < 0.3 else (m + 0.3 if m <= 2.7 else 4.3)
        return math.copysign(out, c)
    r4 = ic.fit_motor(3, motor_rows(motor4, ic.MOTOR_LEVELS[3], gravity=0.21))
    assert r4.offset == pytest.approx(0.3) and r4.saturation == pytest.approx(4.3)
    values = ic.corrections({0: r1, 2: r3, 3: r4}, ident)
    assert values['dead_band'][0] == pytest.approx(3.0)
    assert values['motor3_scale'] == pytest.approx(0.75)
    assert values['motor3_offset'] == pytest.approx(-2.5)
    assert (values['motor4_offset'], values['motor4_threshold']) == (0.3, 0.6)
    with pytest.raises(ic.IdentificationError, match='power-off'):
        ic.fit_motor(2, motor_rows(lambda c: c, (10.0, 20.0)))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-30.0, 30.0, allow_nan=False), min_size=4, max_size=4),
       st.floats(-5.0, 5.0, allow_nan=False))
def test_corrected_output_inverts_the_motor_correction(ident, desired, motor3_offset):
    ident = replace(ident, motor3_offset=motor3_offset)
    desired = np.array(desired)
    desired[2] *= 5.0
    command = motor_correction(desired, ident)
    inside = np.abs(command) < ident.command_limit
    # Inside the limits; motors 1 and 2 where the desired effort is not 0 (the dead band
    # maps every desired effort to beyond it, and 0 to 0).
    np.testing.assert_allclose(corrected_output(command, ident)[inside], desired[inside],
                               atol=1e-9)


def test_the_conservative_choice_never_over_compensates(ident):
    base = yaml.safe_load(share_file('config/identified.yaml').read_text())
    points = (ic.SweepPoint(0.01, 0.0, 0.0, 53.47, 12.4), ic.SweepPoint(0.1, 0.0, 0.0, 53.5,
                                                                        16.8))
    friction = {2: ic.FrictionResult(2, points, 12.1, 45.0, 53.47)}
    motors = {2: ic.MotorResult(2, (), 51.04, 1 / 0.75, 0.0)}
    safe = ic.updated_identified(base, motors=motors, friction=friction)
    assert safe['gravity_load'][2] == 51.0            # the power-off value, rounded down
    assert safe['coulomb_friction'][2] == 12.1
    fitted = ic.updated_identified(base, motors=motors, friction=friction,
                                   conservative=False)
    assert fitted['gravity_load'][2] == pytest.approx((51.04 + 53.47) / 2)
    assert base['gravity_load'][2] == 51.0 and fitted is not base


# --- raw mode ---------------------------------------------------------------------------------
def test_raw_settings_are_validated():
    with pytest.raises(ControlConfigError, match='raw_servo needs 4'):
        RawSettings.create(servo=(True, False))
    with pytest.raises(ControlConfigError, match='raw_sine_frequency_hz'):
        RawSettings.create(sine_frequency_hz=80.0)
    with pytest.raises(ControlConfigError, match='raw_effort must be finite'):
        RawSettings.create(effort=(0.0, math.nan, 0.0, 0.0))
    with pytest.raises(ControlConfigError, match='raw_sine_amplitude must be >= 0'):
        RawSettings.create(sine_amplitude=(0.0, -0.1, 0.0, 0.0))


def raw_cycle(model, ident):
    cycle = ControllerCycle(model, ident, pd_gains=default_pd_gains(),
                            admittance_gains=default_gains(), dt_s=1e-3, mode='raw')
    return cycle


def test_raw_mode_sends_the_effort_without_any_correction(model, ident):
    cycle = raw_cycle(model, ident)
    q = np.array(ic.START_Q)
    cycle.request_raw(RawSettings.create(servo=(False, True, True, True),
                                         effort=(5.0, 0.0, 0.0, 0.0)))
    out = cycle.step(0, q, np.zeros(4), np.zeros(4))
    # No dead band added to motor 1, no gravity on motor 3: the robot at its reference.
    np.testing.assert_allclose(out.command, [5.0, 0.0, 0.0, 0.0], atol=1e-12)
    out = cycle.step(1_000_000, q + np.array([0.1, 0.0, 0.0, 0.0]), np.zeros(4), np.zeros(4))
    assert out.command[0] == 5.0                       # unservoed: no PD effort on it
    # Servoed again: bumpless (the reference followed the actuator, the integral is empty).
    cycle.request_raw(RawSettings())
    out = cycle.step(2_000_000, q + np.array([0.1, 0.0, 0.0, 0.0]), np.zeros(4), np.zeros(4))
    assert abs(out.command[0]) < 1e-9


def test_raw_mode_sine_and_coulomb_feed_forward(model, ident):
    q = np.array(ic.START_Q)
    cycles = {}
    for ff in (0.0, 4.0):
        cycle = cycles[ff] = raw_cycle(model, ident)
        cycle.step(0, q, np.zeros(4), np.zeros(4))
        cycle.request_raw(RawSettings.create(sine_amplitude=(0.0, 0.01, 0.0, 0.0),
                                             sine_frequency_hz=2.0, coulomb_ff=(0, ff, 0, 0)))
    # At phase 0 the reference moves + at A w: the PD pulls by kd A w, plus the feed-forward.
    out = {ff: c.step(1_000_000, q, np.zeros(4), np.zeros(4)).command for ff, c in
           cycles.items()}
    kd = default_pd_gains().kd[1]
    assert out[0.0][1] == pytest.approx(kd * 0.01 * 2 * math.pi * 2.0, rel=1e-9)
    assert out[4.0][1] - out[0.0][1] == pytest.approx(4.0)
    # 3/8 of a period on, the reference moves back: the feed-forward pushes the other way.
    for k in range(2, 189):
        out = {ff: c.step(k * 1_000_000, q, np.zeros(4), np.zeros(4)).command
               for ff, c in cycles.items()}
    assert out[4.0][1] - out[0.0][1] == pytest.approx(-4.0)


def test_raw_is_a_mode_of_the_controller_and_others_still_switch(model, ident):
    cycle = raw_cycle(model, ident)
    q = np.array(ic.START_Q)
    cycle.step(0, q, np.zeros(4), np.zeros(4))
    cycle.request_mode('nac')
    out = cycle.step(1_000_000, q, np.zeros(4), np.zeros(4))
    assert cycle.mode == 'nac' and any('mode nac' in e for e in out.events)
    # NAC compensates gravity (51 N on motor 3, through its 0.75 correction): raw does not.
    assert out.command[2] == pytest.approx(0.75 * 51.0, abs=1.0)


# --- the hand ---------------------------------------------------------------------------------
def test_the_hand_moves_the_tool_along_a_joint_path_and_the_sensor_reads_the_effort(
        make_world, model):
    world = make_world(q=ic.START_Q)
    hand = Hand(world, model)
    with pytest.raises(HandError, match='does not hold'):
        hand.set_target(ic.START_Q, (0.1,) * 4)
    hand.grab()
    target = np.array(ic.START_Q) + np.array([0.05, 0.0, 0.0, 0.0])
    with pytest.raises(HandError, match='outside the joint limits'):
        hand.set_target(np.array(ic.START_Q) + np.array([0, 0, 1.0, 0]), (0.1,) * 4)
    hand.set_target(target, (0.1, 1.0, 0.1, 1.0))
    for _ in range(800):
        world.step(np.array([6.0, 0.0, 51.0 * 0.75, 0.0]))
    q = world.arm_state().position
    assert q[0] == pytest.approx(target[0], abs=2e-3)          # moved by the hand
    assert np.all(np.abs(q[1:] - target[1:]) < 2e-3)            # and held elsewhere
    hand.release()
    assert not hand.holding


# --- the command line -----------------------------------------------------------------------
def test_write_atomically_keeps_the_old_file_when_writing_fails(tmp_path, monkeypatch):
    path = tmp_path / 'identified.yaml'
    path.write_text('old')

    def broken(*args):
        raise OSError('disk full')
    monkeypatch.setattr(identify.os, 'replace', broken)
    with pytest.raises(OSError, match='disk full'):
        identify.write_atomically(path, 'new')
    assert path.read_text() == 'old'
    assert [p.name for p in tmp_path.iterdir()] == ['identified.yaml']


def test_a_bad_base_file_stops_before_anything_runs(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('coulomb_friction: [1, 2]\n')
    output = tmp_path / 'identified.yaml'
    output.write_text('untouched')
    with pytest.raises(SystemExit) as stop:
        identify.main(['friction', '--offline', '--base', str(bad), '--output', str(output)])
    assert stop.value.code == 2
    assert 'cannot read' in capsys.readouterr().err
    assert output.read_text() == 'untouched'


def test_an_experiment_beyond_the_joint_limits_names_the_joint(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(ic, 'SWEEP_TRAVEL', (0.5, 1.0, 0.5, 3.0))     # z would leave 0..-0.195
    output = tmp_path / 'identified.yaml'
    with pytest.raises(SystemExit) as stop:
        identify.main(['friction', '--joint', '3', '--offline', '--output', str(output)])
    assert stop.value.code == 1
    err = capsys.readouterr().err
    assert 'motor3 friction' in err and 'outside the limits' in err and 'untouched' in err
    assert not output.exists()
