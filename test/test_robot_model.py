"""Robot model: FK against the closed form, Jacobian against finite differences, H(q)."""

import math

import numpy as np
import pytest

from adept_common.robot import NutAndBolt, parse_transmission, RobotModel, RobotModelError

pytestmark = pytest.mark.unit

L1, L2 = 0.425, 0.375
TCP_Z0 = 0.31     # TCP height at q3 = 0: column 0.7 - link2 drop 0.1 - stack 0.29
THESIS_INERTIA = (6.5, 2.1, 18.0, 0.008)
RNG = np.random.default_rng(7)


def random_q(model):
    return RNG.uniform(model.lower * 0.9, model.upper * 0.9)


def test_forward_kinematics_matches_closed_form_scara(model):
    for _ in range(20):
        q = random_q(model)
        x = L1 * math.cos(q[0]) + L2 * math.cos(q[0] + q[1])
        y = L1 * math.sin(q[0]) + L2 * math.sin(q[0] + q[1])
        expected = np.array([x, y, TCP_Z0 + q[2], q[0] + q[1] + q[3]])
        np.testing.assert_allclose(model.forward_kinematics(q), expected, atol=1e-12)


def test_fk_yaw_agrees_with_the_frame_rotation(model):
    q = random_q(model)
    rotation = model.frame_placement(q, 'tcp').rotation
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    assert math.remainder(model.forward_kinematics(q)[3] - yaw, 2 * math.pi) == \
        pytest.approx(0.0, abs=1e-12)


def test_jacobian_matches_finite_differences(model):
    eps = 1e-6
    for _ in range(10):
        q = random_q(model)
        numeric = np.column_stack([
            (model.forward_kinematics(q + eps * e) - model.forward_kinematics(q - eps * e))
            / (2 * eps) for e in np.eye(4)])
        np.testing.assert_allclose(model.jacobian(q), numeric, atol=1e-8)


def test_inertia_is_symmetric_positive_definite(model):
    for _ in range(10):
        h = model.inertia(random_q(model))
        np.testing.assert_allclose(h, h.T, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(h) > 0.0)


def test_apparent_inertias_at_the_90_degree_pose_match_the_thesis(model):
    h = model.inertia(np.array([0.3, math.pi / 2, -0.1, 0.4]))
    for joint, expected in enumerate(THESIS_INERTIA):
        assert h[joint, joint] == pytest.approx(expected, rel=0.05), f'joint{joint + 1}'


def test_inverse_kinematics_round_trip(model):
    for _ in range(20):
        q = random_q(model)
        pose = model.forward_kinematics(q)
        q_back = model.inverse_kinematics(pose, elbow_sign=np.sign(q[1]))
        np.testing.assert_allclose(model.forward_kinematics(q_back)[:3], pose[:3], atol=1e-9)
        assert math.remainder(model.forward_kinematics(q_back)[3] - pose[3], 2 * math.pi) == \
            pytest.approx(0.0, abs=1e-9)


def test_inverse_kinematics_refuses_unreachable_poses(model):
    with pytest.raises(RobotModelError, match='out of reach'):
        model.inverse_kinematics([1.0, 0.0, 0.2, 0.0])
    with pytest.raises(RobotModelError, match='outside the limits'):
        model.inverse_kinematics([0.5, 0.2, 0.5, 0.0])     # above the top of the stroke


def test_nut_and_bolt_mapping_conserves_power():
    coupling = NutAndBolt(0.004)
    q_dot = RNG.normal(size=4)
    tau_joint = RNG.normal(size=4)
    psi_dot = coupling.actuator_positions(q_dot)
    tau_act = coupling.actuator_efforts(tau_joint)
    assert psi_dot @ tau_act == pytest.approx(q_dot @ tau_joint, abs=1e-12)
    np.testing.assert_allclose(coupling.joint_efforts(tau_act), tau_joint, atol=1e-12)
    np.testing.assert_allclose(coupling.joint_positions(psi_dot), q_dot, atol=1e-12)


def test_turning_the_bolt_with_the_nut_held_moves_z_one_lead_per_turn(model):
    coupling = model.coupling
    psi = coupling.actuator_positions(np.array([0.0, 1.0, -0.1, 0.0]))
    psi[3] += 2 * math.pi
    lead = parse_transmission(model_urdf_text()).coupling.lead_m_per_rad * 2 * math.pi
    assert coupling.joint_positions(psi)[2] - (-0.1) == pytest.approx(lead)
    # the lead reflects the 51 N gravity load onto motor 4 as the thesis' 0.21 N m
    assert coupling.actuator_efforts(np.array([0, 0, 51.0, 0]))[3] == pytest.approx(0.21,
                                                                                    rel=1e-3)


def model_urdf_text():
    from adept_common.resources import share_file
    return share_file('urdf/adept_one.urdf').read_text()


def test_a_urdf_without_the_transmission_is_refused():
    text = model_urdf_text()
    start = text.index('<transmission')
    end = text.index('</transmission>') + len('</transmission>')
    with pytest.raises(RobotModelError, match='no force_guided_assembly/NutAndBolt'):
        RobotModel(text[:start] + text[end:])


def test_unknown_tip_frame_is_refused():
    with pytest.raises(RobotModelError, match="no frame 'nowhere'"):
        RobotModel(model_urdf_text(), tip_frame='nowhere')


def test_sensor_frame_yaw_is_the_joint_sum_plus_its_mount_offset(model):
    offset = model.flange_frame_yaw_offset('jr3_sensor')
    assert offset == pytest.approx(math.radians(30.0), abs=1e-6)    # the URDF's mount
    for _ in range(10):
        q = random_q(model)
        rotation = model.frame_placement(q, 'jr3_sensor').rotation
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        assert math.remainder(q[0] + q[1] + q[3] + offset - yaw, 2 * math.pi) == \
            pytest.approx(0.0, abs=1e-12)


def test_yaw_offset_is_refused_for_frames_that_do_not_turn_with_joint4(model):
    with pytest.raises(RobotModelError, match="'link2' does not turn with joint4"):
        model.flange_frame_yaw_offset('link2')
