"""NAC claims and controller cost: the table of the NAC issue, then one JSON line.

Claims (thesis 4.1-4.3, 5.4) on the closed loop with the plant's friction, as in
test/test_nac_claims.py; controller compute time per cycle (median, p99); the graph's
lockstep rate with `nac` active in free space.
"""

import json
import math
import os
import statistics
import tempfile
import time

import numpy as np

from adept_nac.admittance import ForceOverride
from adept_nac.control import actuator_command
from assembly_rigs import claims
from assembly_rigs.closed_loop import ClosedLoop
from assembly_rigs.graph import lockstep_rate

CYCLES = 3000


def claim_rows() -> list:
    """(claim, nac figure, comparison figure, target text, pass) per claim."""
    rows = []
    nac = claims.settling(mode='nac')
    poor = claims.settling(mode='nac_original', kp_scale=0.1)
    rows.append(('1 settling: robot error mm / deg, model error mm (nac | nac_original, Kp/10)',
                 f"{nac['robot_error_m'] * 1e3:.3f} / "
                 f"{math.degrees(nac['robot_yaw_error_rad']):.3f} / "
                 f"{nac['model_error_mean_m'] * 1e3:.3f}",
                 f"model {poor['model_error_mean_m'] * 1e3:.3f}", '<0.5 mm, <0.2 deg; drift',
                 nac['robot_error_m'] < 0.5e-3
                 and nac['robot_yaw_error_rad'] < math.radians(0.2)
                 and poor['model_error_mean_m'] > 10 * nac['model_error_mean_m']))
    f_nac, f_ifc = claims.breakaway_force(mode='nac'), claims.breakaway_force(mode='ifc')
    rows.append(('2 friction masking: push that moves the tip 0.5 mm, N (nac | ifc)',
                 f'{f_nac:.2f}', f'{f_ifc:.2f}', 'nac <= 0.2 ifc', f_nac <= 0.2 * f_ifc))
    step = claims.step_response()
    (wn, zeta), (wn_i, zeta_i) = step['robot'], step['ideal']
    rows.append(('3 second order: wn rad/s, zeta (robot | ideal K, B, Lambda)',
                 f'{wn:.2f}, {zeta:.3f}', f'{wn_i:.2f}, {zeta_i:.3f}', 'within 15%',
                 abs(wn / wn_i - 1) < 0.15 and abs(zeta / zeta_i - 1) < 0.15))
    for k_z in (1000.0, 10000.0):
        press = claims.plate_press(k_z=k_z)
        rows.append((f'4 plate, K_z {k_z:.0f}: mean force N, ripple % (| K 10 mm)',
                     f"{press['mean_n']:.2f}, {press['ripple'] * 100:.2f}%",
                     f"{press['expected_n']:.1f}", 'within 5%, ripple < 5%',
                     abs(press['mean_n'] / press['expected_n'] - 1) < 0.05
                     and press['ripple'] < 0.05))
    r_nac, r_ifc = claims.coupling_ripple(mode='nac'), claims.coupling_ripple(mode='ifc')
    rows.append(('5 coupling: p2p z force N, flange +-0.3 rad at 3 Hz (nac | ifc)',
                 f'{r_nac:.2f}', f'{r_ifc:.2f}', 'nac <= 0.5 ifc', r_nac <= 0.5 * r_ifc))
    return rows


def compute_time_us() -> tuple:
    """Median and p99 of one controller cycle (law + corrections), microseconds."""
    loop = ClosedLoop(mode='nac', gains=claims.gains(), q0=claims.POSE_Q)
    controller, model, ident = loop.controller, loop.model, loop.ident
    start = model.forward_kinematics(np.array(claims.POSE_Q))
    target = start + np.array([0.02, 0.0, 0.0, 0.0])
    samples = []
    for _ in range(CYCLES):
        state = loop.world.arm_state()
        t0 = time.perf_counter()
        tau, ff, _ = controller.update(state.position, state.velocity, target, np.zeros(4),
                                       np.zeros(4), ForceOverride.none())
        command = actuator_command(tau, model.coupling, ident, friction_ff=ff)
        samples.append((time.perf_counter() - t0) * 1e6)
        loop.world.step(command)
    loop.close()
    return statistics.median(samples), float(np.percentile(samples, 99))


# In contact: a plate 5 mm below the home TCP (0.425, 0.375, 0.21), attractor 10 mm into it.
CONTACT_PARAMS = """adept_sim:
  ros__parameters:
    plate: [0.425, 0.375, 0.205, 0.1, 0.1, 0.01]
nac_controller:
  ros__parameters:
    initial_target: [0.425, 0.375, 0.195, 1.5707963]
"""


def graph_rate_nac(*, contact: bool) -> float:
    """Lockstep steps/s of the separate-process graph in mode nac (the default)."""
    if not contact:
        return lockstep_rate([])
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as params:
        params.write(CONTACT_PARAMS)
    try:
        return lockstep_rate(['--params-file', params.name])
    finally:
        os.unlink(params.name)


def main() -> None:
    """Print the table and the JSON line."""
    rows = claim_rows()
    median_us, p99_us = compute_time_us()
    rate = graph_rate_nac(contact=False)
    rate_contact = graph_rate_nac(contact=True)
    print(f"{'claim':<80}{'nac':>22}{'comparison':>16}  {'target':<28}result")
    for claim, nac, other, target, ok in rows:
        print(f"{claim:<80}{nac:>22}{other:>16}  {target:<28}{'pass' if ok else 'FAIL'}")
    print(f'controller cycle: median {median_us:.1f} us, p99 {p99_us:.1f} us (target median '
          '<= 150 us)')
    print(f'graph, separate processes, mode nac: free space {rate:.0f} steps/s '
          f'(RTF {rate / 1000:.2f}), pressing on a plate {rate_contact:.0f} steps/s '
          f'(RTF {rate_contact / 1000:.2f})')
    print(json.dumps({'claims_passed': sum(r[4] for r in rows), 'claims': len(rows),
                      'claim5_p2p_nac_n': float(rows[-1][1]),
                      'claim5_p2p_ifc_n': float(rows[-1][2]),
                      'cycle_median_us': round(median_us, 1), 'cycle_p99_us': round(p99_us, 1),
                      'graph_nac_steps_per_s': round(rate),
                      'graph_nac_contact_steps_per_s': round(rate_contact)}))


if __name__ == '__main__':
    main()
