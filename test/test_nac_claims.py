"""The thesis' NAC claims on the simulated robot with its friction (one test each)."""

import math

import pytest

from assembly_rigs import claims

pytestmark = pytest.mark.closed_loop


def test_nac_settles_where_the_original_law_drifts():
    nac = claims.settling(mode='nac')
    assert nac['robot_error_m'] < 0.5e-3
    assert nac['robot_yaw_error_rad'] < math.radians(0.2)
    assert nac['model_error_mean_m'] < 0.1e-3         # the model rests on the attractor
    assert nac['robot_speed_last_s'] < 1e-3           # no limit cycle (m/s)
    poor = claims.settling(mode='nac_original', kp_scale=0.1)
    assert poor['model_error_mean_m'] > 10 * nac['model_error_mean_m']


def test_nac_masks_the_joint_friction():
    nac = claims.breakaway_force(mode='nac')
    ifc = claims.breakaway_force(mode='ifc')
    assert math.isfinite(ifc)
    assert nac <= 0.2 * ifc


def test_step_response_is_the_second_order_system_of_k_b_and_lambda():
    result = claims.step_response()
    (wn, zeta), (wn_ideal, zeta_ideal) = result['robot'], result['ideal']
    assert wn == pytest.approx(wn_ideal, rel=0.15)
    assert zeta == pytest.approx(zeta_ideal, rel=0.15)


@pytest.mark.parametrize('k_z', [1000.0, 10000.0])
def test_pressing_on_a_rigid_plate_is_steady_at_the_spring_force(k_z):
    result = claims.plate_press(k_z=k_z)
    assert result['ripple'] < 0.05
    assert result['mean_n'] == pytest.approx(result['expected_n'], rel=0.05)


def test_nac_rejects_the_j3_j4_coupling_in_contact():
    nac = claims.coupling_ripple(mode='nac')
    ifc = claims.coupling_ripple(mode='ifc')
    assert nac <= 0.5 * ifc
