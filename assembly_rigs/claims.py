"""The thesis' claims about NAC (4.1-4.3, 5.4), each as one measurement on the closed loop.

Shared by test/test_nac_claims.py (assertions) and bench/nac_claims.py (the table). Every
function returns (NAC figure, comparison figure) and runs deterministically (no noise).
"""

import math

import numpy as np

from adept_nac.admittance import AdmittanceGains, damping_for, DEFAULT_ADMITTANCE
from assembly_rigs.closed_loop import ClosedLoop

POSE_Q = (0.3, math.pi / 2, -0.1, 0.2)
J3_INERTIA_KG = 18.0


def gains(*, k_vir=tuple(DEFAULT_ADMITTANCE['k_vir']), b_vir=None, kp_scale: float = 1.0):
    """Claim gains: the controller's defaults; z damping ratio 0.8 on the J3 inertia."""
    if b_vir is None:
        b_vir = (150.0, 150.0, 2 * 0.8 * math.sqrt(k_vir[2] * J3_INERTIA_KG), 0.4)
    d = DEFAULT_ADMITTANCE
    return AdmittanceGains.create(k_vir=list(k_vir), b_vir=list(b_vir),
                                  kp=list(np.multiply(d['nac_kp'], kp_scale)),
                                  kv=list(np.multiply(d['nac_kv'], kp_scale)),
                                  max_distance=list(d['max_distance']),
                                  max_wrench=list(d['max_wrench']))


def _loop(mode, g, identified_file=None):
    return ClosedLoop(mode=mode, gains=g, q0=POSE_Q, identified_file=identified_file)


def settling(*, mode: str = 'nac', kp_scale: float = 1.0, seconds: float = 5.0,
             identified_file=None) -> dict:
    """Claim 1: free space, stationary attractor; errors of the robot and of the model."""
    loop = _loop(mode, gains(kp_scale=kp_scale), identified_file)
    try:
        start = loop.model.forward_kinematics(np.array(POSE_Q))
        target = start + np.array([0.02, -0.01, 0.005, 0.1])
        rec = loop.run(int(seconds * 1000), lambda t: (target, np.zeros(4))).arrays()
    finally:
        loop.close()
    robot_error = rec['robot'][-1] - target
    model_distance = np.linalg.norm(rec['model'][:, :3] - target[:3], axis=1)
    return {'robot_error_m': float(np.linalg.norm(robot_error[:3])),
            'robot_yaw_error_rad': abs(float(robot_error[3])),
            'model_error_mean_m': float(model_distance[-2000:].mean()),
            'robot_speed_last_s': float(np.abs(np.diff(rec['robot'][-1000:, :3], axis=0))
                                        .max() * 1000)}


def breakaway_force(*, mode: str, rate_n_per_s: float = 8.0, moved_m: float = 0.5e-3,
                    identified_file=None) -> float:
    """Claim 2: a slowly rising push on the tip; the force at which the robot has moved."""
    loop = _loop(mode, gains(), identified_file)
    try:
        start = loop.model.forward_kinematics(np.array(POSE_Q))
        rec = loop.run(8000, lambda t: (start, np.zeros(4)),
                       external=lambda t: np.array([0.0, rate_n_per_s * t, 0.0])).arrays()
    finally:
        loop.close()
    moved = np.linalg.norm(rec['robot'][:, :2] - start[:2], axis=1) > moved_m
    return float(rate_n_per_s * rec['t'][np.argmax(moved)]) if moved.any() else math.inf


def step_response(*, step_m: float = 0.02, ratio: float = 0.3) -> dict:
    """Claim 3: x step in free space; (wn, zeta) of the robot and of the ideal K, B, Lambda."""
    k_vir = np.array([1500.0, 1500.0, 3000.0, 10.0])
    probe = _loop('nac', gains())
    lam = probe.controller.cartesian_inertia(np.array(POSE_Q))
    probe.close()
    b_vir = damping_for(ratio, np.diag(k_vir), lam)
    loop = _loop('nac', gains(k_vir=k_vir, b_vir=b_vir))
    step = np.array([step_m, 0.0, 0.0, 0.0])
    try:
        start = loop.model.forward_kinematics(np.array(POSE_Q))
        rec = loop.run(1500, lambda t: (start + step, np.zeros(4))).arrays()
    finally:
        loop.close()
    robot = fit_second_order(rec['t'] + 1e-3, rec['robot'][:, 0] - start[0], step_m)
    ideal = ideal_step(lam, np.diag(k_vir), np.diag(b_vir), step)
    return {'robot': robot, 'ideal': ideal, 'lambda_xx_kg': float(lam[0, 0])}


def fit_second_order(t: np.ndarray, x: np.ndarray, final: float) -> tuple:
    """(wn, zeta) of an underdamped step response from its overshoot and peak time."""
    peak = int(np.argmax(x))
    overshoot = (x[peak] - final) / final
    zeta = -math.log(overshoot) / math.sqrt(math.pi ** 2 + math.log(overshoot) ** 2)
    return math.pi / (t[peak] * math.sqrt(1.0 - zeta ** 2)), zeta


def ideal_step(lam, k, b, step, *, seconds: float = 1.5, dt: float = 1e-4) -> tuple:
    """(wn, zeta) of Lambda e'' + B e' + K e = K step: what K_vir, B_vir, Lambda imply."""
    e, ed, xs = np.zeros(4), np.zeros(4), []
    for _ in range(int(seconds / dt)):
        ed = ed + np.linalg.solve(lam, k @ (step - e) - b @ ed) * dt
        e = e + ed * dt
        xs.append(e[0])
    stride = int(round(1e-3 / dt))
    samples = np.array(xs)[stride - 1::stride]
    return fit_second_order((np.arange(samples.size) + 1) * 1e-3, samples, step[0])


def plate_press(*, k_z: float, depth_m: float = 0.010) -> dict:
    """Claim 4: attractor depth_m below a rigid plate; steady force and its ripple."""
    loop = _loop('nac', gains(k_vir=(2000.0, 2000.0, k_z, 5.0)))
    try:
        start = loop.model.forward_kinematics(np.array(POSE_Q))
        top = start[2] - 0.005
        loop.world.add_box((0.1, 0.1, 0.01), (start[0], start[1], top - 0.01))
        target = start.copy()
        target[2] = top - depth_m
        rec = loop.run(4000, lambda t: (target, np.zeros(4))).arrays()
    finally:
        loop.close()
    fz = rec['f_env'][:, 2]
    contact = int(np.argmax(fz > 5.0))
    steady = fz[contact + 500:]
    return {'mean_n': float(steady.mean()), 'expected_n': k_z * depth_m,
            'ripple': float((steady.max() - steady.min()) / steady.mean())}


def coupling_ripple(*, mode: str, amplitude_rad: float = 0.3, hz: float = 3.0) -> float:
    """Claim 5: pressing 30 N on the plate, flange oscillating about z: p2p z-force (N)."""
    loop = _loop(mode, gains(k_vir=(2000.0, 2000.0, 3000.0, 20.0),
                             b_vir=(150.0, 150.0, 372.0, 0.32)))
    try:
        start = loop.model.forward_kinematics(np.array(POSE_Q))
        top = start[2] - 0.002
        loop.world.add_box((0.1, 0.1, 0.01), (start[0], start[1], top - 0.01))
        w = 2 * math.pi * hz

        def attractor(t):
            pose, velocity = start.copy(), np.zeros(4)
            pose[2] = top - 0.010
            if t > 1.0:
                pose[3] += amplitude_rad * math.sin(w * t)
                velocity[3] = amplitude_rad * w * math.cos(w * t)
            return pose, velocity
        rec = loop.run(4000, attractor).arrays()
    finally:
        loop.close()
    fz = rec['f_env'][1500:, 2]
    return float(fz.max() - fz.min())
