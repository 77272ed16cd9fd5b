"""The JR3 chain: decoupling, tare, saturation, filter, base frame, seeded noise."""

import math

import numpy as np
import pytest
import yaml

from adept_common.resources import share_file
from adept_sim.ft_processing import (Butterworth2, FtConfig, FtConfigError, FtProcessor,
                                     wrench_to_base)

pytestmark = pytest.mark.unit


def board_config(**overrides):
    params = yaml.safe_load(share_file('config/ft_sensor.yaml').read_text())
    matrix = np.array(params['ft_sensor']['ros__parameters']['decoupling_matrix'])
    values = dict(decoupling=matrix.reshape(6, 6), noise_std=np.zeros(6), cutoff_hz=60.0,
                  dt_s=1e-3, saturation_force_n=85.0, tare_samples=50)
    values.update(overrides)
    return FtConfig(**values)


def test_filter_has_unit_dc_gain_and_minus_3_db_at_cutoff():
    dt, cutoff = 1e-3, 50.0
    lowpass = Butterworth2(cutoff, dt, channels=1)
    out = [lowpass(np.array([1.0]))[0] for _ in range(500)]
    assert out[-1] == pytest.approx(1.0, abs=1e-9)
    lowpass = Butterworth2(cutoff, dt, channels=1)
    lowpass.reset(np.zeros(1))
    t = np.arange(4000) * dt
    y = np.array([lowpass(np.array([math.sin(2 * math.pi * cutoff * ti)]))[0] for ti in t])
    assert np.max(np.abs(y[2000:])) == pytest.approx(1 / math.sqrt(2), rel=0.03)


@pytest.mark.parametrize('overrides, message', [
    ({'cutoff_hz': 600.0}, 'cutoff_hz must lie in'),
    ({'decoupling': np.eye(5)}, 'decoupling matrix needs 36 values'),
    ({'noise_std': -np.ones(6)}, 'noise_std needs 6 finite, non-negative'),
    ({'noise_std': np.array([np.nan, 0.3, 0.3, 0.01, 0.01, 0.01])},
     'noise_std needs 6 finite, non-negative'),
    ({'noise_std': np.full(6, np.inf)}, 'noise_std needs 6 finite'),
    ({'noise_std': np.array([50.0, 0.3, 0.3, 0.01, 0.01, 0.01])}, 'above the sensor range'),
    ({'decoupling': np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])}, 'singular or nearly so'),
    ({'decoupling': np.ones((6, 6))}, 'singular or nearly so'),
    ({'saturation_force_n': float('nan')}, 'saturation_force_n must be positive'),
])
def test_bad_board_parameters_are_refused(overrides, message):
    with pytest.raises(FtConfigError, match=message):
        board_config(**overrides)


def test_noise_is_reproducible_from_the_seed():
    config = board_config(noise_std=np.full(6, 0.5))
    runs = []
    for seed in (3, 3, 4):
        processor = FtProcessor(config, seed=seed)
        runs.append([processor.process(np.zeros(6)) for _ in range(50)])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def read_load(world, processor, force_base, steps=300):
    """Hold the arm (brake), tare, then push the tip; return the base-frame reading."""
    world.set_brake(True)
    for _ in range(200):
        world.step(np.zeros(4))
        processor.process(world.raw_sensor())
    processor.tare()
    world.apply_external_force(force_base)
    for _ in range(steps):
        world.step(np.zeros(4))
        wrench_sensor = processor.process(world.raw_sensor())
    world.consume_external_force()
    rotation = world_rotation(world, 'jr3_sensor')
    return wrench_to_base(wrench_sensor, rotation)


def world_rotation(world, link):
    import pybullet as pb
    _, quaternion = world.link_pose(link)
    return np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3)


@pytest.mark.parametrize('q', [[0.0, math.pi / 2, -0.1, 0.0], [1.0, -1.2, -0.05, 2.0],
                               [-2.0, 0.4, -0.15, -1.0]])
def test_a_known_static_load_reads_back_in_the_base_frame(make_world, q):
    world = make_world(q=q)
    processor = FtProcessor(board_config(), seed=0)
    force = np.array([12.0, -7.0, 25.0])
    wrench = read_load(world, processor, force)
    # Within the calibration's residual (about 1%) and Bullet's reaction.
    np.testing.assert_allclose(wrench[:3], force, atol=0.3 + 0.012 * np.linalg.norm(force))
    # Moment about the sensor origin of the force acting at the peg tip. With the RCC locked
    # by joint motors, Bullet's reaction moment deviates by up to ~5% (README, limitations).
    tip, _ = world.link_pose('tcp')
    origin, _ = world.link_pose('jr3_sensor')
    expected = np.cross(tip - origin, force)
    np.testing.assert_allclose(wrench[3:], expected, atol=0.06 * np.linalg.norm(expected))


def test_tilt_about_the_tool_point_is_small_for_a_push_at_the_tip(make_world, model):
    # A push at the peg tip has no moment about the tool point; about the sensor it has one
    # (sideways force times the lever). RobotModel.tool_tilt moves the reference down.
    world = make_world(q=[0.0, math.pi / 2, -0.1, 0.0])
    processor = FtProcessor(board_config(), seed=0)
    force = np.array([15.0, -10.0, 20.0])
    wrench = read_load(world, processor, force)
    tip, _ = world.link_pose('tcp')
    origin, _ = world.link_pose('jr3_sensor')
    assert model.sensor_above_tip_m == pytest.approx(origin[2] - tip[2], abs=1e-6)
    about_sensor = np.hypot(*wrench[3:5])
    assert about_sensor > 3.0
    assert np.hypot(*model.tool_tilt(wrench)) < 0.06 * about_sensor


def test_the_vendor_matrix_leaves_the_thesis_calibration_residual():
    """Thesis ch. 2: calibrated to ~1 N and ~0.5 N m, not exactly; no force reads as moment."""
    plant = yaml.safe_load(share_file('config/plant.yaml').read_text())
    crosstalk = np.array(plant['sensor']['crosstalk']).reshape(6, 6)
    residual = board_config().decoupling @ crosstalk - np.eye(6)
    force_error = 90.0 * np.abs(residual[:3, :3]).sum(axis=1)      # the 0-90 N gauge
    torque_error = 20.0 * np.abs(residual[3:, 3:]).sum(axis=1)
    assert np.all(force_error > 0.3) and np.all(force_error < 1.5)
    assert np.all(torque_error > 0.1) and np.all(torque_error < 0.7)
    assert np.all(residual[3:, :3] == 0.0) and np.all(residual[:3, 3:] == 0.0)


def test_without_decoupling_the_crosstalk_shows(make_world):
    world = make_world(q=[0.0, math.pi / 2, -0.1, 0.0])
    processor = FtProcessor(board_config(decoupling=np.eye(6)), seed=0)
    wrench = read_load(world, processor, np.array([0.0, 0.0, 40.0]))
    assert abs(wrench[2] - 40.0) > 1.0          # crosstalk gain 1.05 on z


def test_horizontal_saturation_is_flagged(make_world):
    world = make_world(q=[0.0, math.pi / 2, -0.1, 0.0])
    processor = FtProcessor(board_config(), seed=0)
    wrench = read_load(world, processor, np.array([120.0, 0.0, 0.0]))
    assert processor.saturated and processor.saturation_count > 0
    assert np.linalg.norm(wrench[:2]) < 120.0 * 0.95


def test_reconfiguring_keeps_the_tare_and_the_recent_samples():
    processor = FtProcessor(board_config(), seed=0)
    for _ in range(60):
        processor.process(np.array([1.0, 2.0, 30.0, 0.0, 0.0, 0.1]))
    bias = processor.tare()
    processor.reconfigure(board_config(cutoff_hz=20.0, tare_samples=10))
    np.testing.assert_array_equal(processor.bias, bias)
    assert len(processor.recent) == 10
    out = [processor.process(np.array([1.0, 2.0, 30.0, 0.0, 0.0, 0.1])) for _ in range(200)]
    np.testing.assert_allclose(out[-1], 0.0, atol=1e-9)      # still tared


def test_a_tare_under_load_is_refused_and_keeps_the_bias():
    # The tool's weight tared at start, then a 20 N press: /ft_sensor/tare must not fold the
    # press into the bias.
    processor = FtProcessor(board_config(), seed=0)
    tool = np.array([0.0, 0.0, -30.0, 0.0, 0.0, 0.0])
    for _ in range(60):
        processor.process(tool)
    bias = processor.tare()                          # the start-up tare: no limits
    for _ in range(60):
        processor.process(tool)
    assert np.allclose(processor.tare(5.0, 0.5), bias, atol=0.5)   # unloaded: accepted
    bias = processor.bias.copy()
    for _ in range(60):
        processor.process(tool + np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0]))
    with pytest.raises(FtConfigError, match=r'sensor loaded: (19|20|21)\.\d N'):
        processor.tare(5.0, 0.5)
    np.testing.assert_array_equal(processor.bias, bias)
    for _ in range(60):
        processor.process(tool + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))
    with pytest.raises(FtConfigError, match=r'0\.\d N and (0\.9\d|1\.0\d) N m'):
        processor.tare(5.0, 0.5)
    np.testing.assert_array_equal(processor.bias, bias)
