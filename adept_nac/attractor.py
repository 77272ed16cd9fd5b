"""The attractor as commanded over time: stamped poses, velocities and force overrides.

Pure numpy. A command takes effect at its stamp (a future stamp: at that sim time; 0 or a
past stamp: at once) and the attractor then moves at the commanded velocity:
p(t) = p_k + v (t - t_k). So a supervisor sends one message per straight segment, not one
per cycle, and a command stamped a few steps ahead lands on the same step in every run.
"""

import numpy as np

from adept_common.small_vectors import any_true
from adept_common.timebase import NANOSECONDS
from adept_nac.admittance import ForceOverride


class AttractorTrack:
    """Pending stamped commands and the attractor they define at any step."""

    def __init__(self) -> None:
        self.pose = None                 # at base_ns
        self.base_ns = 0
        self.velocity = np.zeros(4)
        self.override = ForceOverride.none()
        self.pending = []                # (stamp_ns, order, kind, value)
        self._order = 0
        self.late = 0                    # commands that arrived after their stamp

    @property
    def ready(self) -> bool:
        """Whether an attractor pose is set."""
        return self.pose is not None

    def hold(self, pose, now_ns: int) -> None:
        """Hold still at pose from now on (pending commands are kept)."""
        self.pose = np.array(pose, dtype=float)
        self.base_ns = int(now_ns)
        self.velocity = np.zeros(4)

    def push(self, stamp_ns: int, kind: str, value, *, now_ns: int = None) -> None:
        """Queue a 'pose', 'velocity' or 'force' (ForceOverride) command for stamp_ns."""
        if kind not in ('pose', 'velocity', 'force'):
            raise ValueError(f'unknown attractor command {kind}')
        if now_ns is not None and 0 < stamp_ns < now_ns:
            self.late += 1
        self.pending.append((int(stamp_ns), self._order, kind, value))
        self._order += 1

    def at(self, now_ns: int) -> tuple:
        """Apply the commands due by now_ns; return (pose, velocity, ForceOverride)."""
        if self.pending:
            due = sorted(c for c in self.pending if c[0] <= now_ns)
            if due:
                self.pending = [c for c in self.pending if c[0] > now_ns]
                for stamp_ns, _, kind, value in due:
                    # Timed from its stamp: the path is the same however late it arrived.
                    self._apply(kind, value, stamp_ns if stamp_ns > 0 else now_ns)
        dt = (now_ns - self.base_ns) / NANOSECONDS
        pose = self.pose + self.velocity * dt if any_true(self.velocity) else self.pose
        return pose, self.velocity, self.override

    def _apply(self, kind: str, value, at_ns: int) -> None:
        if kind == 'pose':
            self.pose = np.array(value, dtype=float)
            self.base_ns = at_ns
        elif kind == 'velocity':
            if self.pose is not None:       # re-base so the attractor does not jump
                self.pose = self.pose + self.velocity * (at_ns - self.base_ns) / NANOSECONDS
            self.base_ns = at_ns
            self.velocity = np.array(value, dtype=float)
        else:
            self.override = value
