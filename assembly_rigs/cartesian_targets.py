"""Move the robot's TCP through Cartesian targets under joint control, through the graph.

Real processes (bringup), lockstep, nac_controller in mode pd (config/joint_control.yaml);
prints the reached poses and errors. The first main job of the project, kept as a check of
the graph and of joint control (test/test_graph.py).
"""

import math
import sys
import time

import numpy as np

from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 pose_errors, wait_for)

# TCP targets (x, y, z m; yaw rad) spread over the workspace.
TARGETS = ((0.45, 0.30, 0.20, 0.3), (0.30, -0.50, 0.15, -1.0), (0.60, 0.10, 0.25, 1.5))
POSITION_TOL_M = 1e-3
YAW_TOL_RAD = math.radians(0.5)
SETTLE_SPEED = 1e-3


def reached(client, target) -> bool:
    """Within tolerance of the target and at rest."""
    if client.joint_state is None:
        return False
    position_error, yaw_error = pose_errors(client.tip_pose(), target)
    return (position_error < POSITION_TOL_M and yaw_error < YAW_TOL_RAD
            and float(np.max(np.abs(client.joint_state[1]))) < SETTLE_SPEED)


def run(targets=TARGETS, *, bringup_args=(), timeout_s: float = 60.0, out=sys.stdout) -> list:
    """Drive the graph through the targets; return rows of (target, reached, errors)."""
    domain = isolated_domain_id()
    rows = []
    with GraphProcess(domain_id=domain, args=list(bringup_args)):
        client = make_client(domain)
        try:
            def ready():
                return (client.joint_state is not None
                        and client.attractor_pub.get_subscription_count() > 0)
            if not wait_for(ready, client, timeout_s):
                raise RuntimeError('the graph did not come up (no /joint_states or no '
                                   'subscriber on /nac/attractor)')
            for target in targets:
                start = time.monotonic()
                client.send_attractor(target)
                ok = wait_for(lambda: reached(client, target), client, timeout_s)
                pose = client.tip_pose()
                position_error, yaw_error = pose_errors(pose, target)
                rows.append({'target': list(target), 'reached': pose.tolist(), 'ok': ok,
                             'position_error_mm': position_error * 1e3,
                             'yaw_error_deg': math.degrees(yaw_error),
                             'sim_time_s': client.stamp_ns * 1e-9,
                             'wall_s': time.monotonic() - start})
        finally:
            client.close()
    print(f"{'target (x y z m, yaw rad)':<30}{'reached':<36}{'err mm':>8}{'err deg':>9}"
          f"{'ok':>5}", file=out)
    for row in rows:
        print(f"{' '.join(f'{v:.3f}' for v in row['target']):<30}"
              f"{' '.join(f'{v:.4f}' for v in row['reached']):<36}"
              f"{row['position_error_mm']:>8.3f}{row['yaw_error_deg']:>9.3f}"
              f"{'yes' if row['ok'] else 'NO':>5}", file=out)
    return rows
