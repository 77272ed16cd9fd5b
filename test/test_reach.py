"""NAC at the edge of the reach, on the closed loop: the arm held short of the stretched elbow."""

import math

import numpy as np
import pytest

from adept_common.robot import HOME_Q
from adept_nac.admittance import default_gains, ELBOW_MIN_RAD
from assembly_rigs.closed_loop import ClosedLoop

pytestmark = pytest.mark.closed_loop


@pytest.mark.parametrize('mode', ['nac', 'nac_original'])
def test_an_attractor_jogged_past_the_reach_holds_the_arm_at_the_edge(mode):
    """Jogged outward at 0.1 m/s to 0.1 m beyond the reach, then held there for 6 s.

    Without a bound on the model, NAC pulled its model and the arm after it through q2 = 0,
    and the arm swung from one elbow to the other (q2 between -0.29 and +0.26 rad) for as
    long as the attractor stayed.
    """
    loop = ClosedLoop(mode=mode, gains=default_gains(), q0=HOME_Q)
    try:
        start = loop.model.forward_kinematics(np.array(HOME_Q))
        outward = start[:2] / math.hypot(*start[:2])
        r0, r_far = math.hypot(*start[:2]), loop.model.l1_m + loop.model.l2_m + 0.1

        def attractor(t):
            r = min(r0 + 0.1 * t, r_far)
            speed = 0.1 if r < r_far else 0.0
            return (np.array([*(outward * r), start[2], start[3]]),
                    np.array([*(outward * speed), 0.0, 0.0]))
        q2, commands = [], []
        for k in range(10000):
            out = loop.step(*attractor(k * 1e-3))
            q2.append(float(loop.world.arm_state().position[1]))
            commands.append(out.command)
        q2 = np.array(q2)
        assert np.all(np.isfinite(commands)) and loop.cycle.nonfinite_commands == 0
        assert np.all(q2 > 0.0), q2.min()                  # never through the stretched arm
        assert q2.min() > 0.8 * ELBOW_MIN_RAD
        assert np.ptp(q2[-2000:]) < 1e-3                   # at rest at the edge
        assert loop.cycle.model_limit_stops > 0
        assert loop.controller.theta[1] == pytest.approx(ELBOW_MIN_RAD)
    finally:
        loop.close()
