"""One assembly run: an automaton, the figures it gathers, and the result every task reports.

Pure Python (no rclpy): the assembly_supervisor node and the offline runner both use it.
The result is one JSON-ready dict of the same shape for every assembly: task, seed,
controller, rcc, strategy, success, outcome, reason, start_time_s, end_time_s and
total_time_s (sim time), figures, and the assembly's parameters.
"""

from dataclasses import dataclass
import math

import numpy as np

from assembly_supervisor.automaton import Automaton, Command, Sense


# A force limit that trips backs the robot off this far (up) before it holds.
BACK_OFF_M = 0.005


@dataclass(frozen=True)
class ForceLimits:
    """Sensed force and z-moment limits of a run, with how long they may be exceeded."""

    max_force_n: float
    max_torque_nm: float
    allowance_s: float


class AssemblyRun:
    """Drive an automaton tick by tick and build its result."""

    def __init__(self, automaton: Automaton, *, task: str, seed: int, controller: str,
                 strategy: str, rcc: str = 'locked', figures=None,
                 parameters: dict = None, limits: ForceLimits = None) -> None:
        self.automaton = automaton
        self.limits = limits
        self.over_since = None            # sim time the limits were first exceeded
        self.meta = {'task': task, 'seed': int(seed), 'controller': controller, 'rcc': rcc,
                     'strategy': strategy}
        if parameters is not None:          # every <task>.* value (bag re-drive uses them)
            self.meta['parameters'] = dict(parameters)
        self.figures_for = figures          # automaton -> dict of task figures
        self.t0 = None
        self.t = None
        self.peak_force = 0.0

    @property
    def finished(self) -> bool:
        """Whether the automaton reached an outcome."""
        return self.automaton.finished

    @property
    def state(self) -> str:
        """The active configuration (or the outcome's final state)."""
        return self.automaton.state_name

    def start(self, sense: Sense) -> None:
        """Enter the automaton's initial state."""
        self.t0 = self.t = sense.t
        self.automaton.start(sense)

    def tick(self, sense: Sense) -> tuple:
        """One control cycle: (Command, transition records)."""
        self.t = sense.t
        force = float(np.linalg.norm(sense.wrench[:3]))
        if math.isfinite(force):
            self.peak_force = max(self.peak_force, force)
        if self.limits is not None and not self.automaton.finished:
            self._check_limits(sense, force)
        return self.automaton.tick(sense)

    def _check_limits(self, sense: Sense, force: float) -> None:
        limits = self.limits
        torque = abs(float(sense.wrench[3]))
        if not (force > limits.max_force_n or torque > limits.max_torque_nm):
            self.over_since = None
            return
        if self.over_since is None:
            self.over_since = sense.t
        if sense.t - self.over_since + 1e-9 < limits.allowance_s:
            return
        what = (f'force {force:.0f} N above {limits.max_force_n:g} N'
                if force > limits.max_force_n
                else f'z moment {torque:.2f} N m above {limits.max_torque_nm:g} N m')
        state = self.automaton.state_name
        self.automaton.fail(f'force limit: {what} for {limits.allowance_s * 1e3:.0f} ms '
                            f'(in {state}); the robot backed off {BACK_OFF_M * 1e3:.0f} mm')
        self.automaton.final_pose = np.array(sense.pose, float) + [0.0, 0.0, BACK_OFF_M, 0.0]

    def abort(self, reason: str = 'aborted on request') -> None:
        """Stop with outcome 'aborted'."""
        self.automaton.abort(reason)

    def fail(self, reason: str) -> None:
        """Stop with outcome 'failed' (e.g. the graph broke down mid-run)."""
        self.automaton.fail(reason)

    def result(self) -> dict:
        """Return the result object (outcome None while running)."""
        a = self.automaton
        figures = {'time_per_state_s': {k: round(v, 3) for k, v in a.time_in.items()},
                   'transitions': len(a.history) - 1,
                   'peak_force_n': round(self.peak_force, 2)}
        if self.figures_for is not None:
            figures.update(self.figures_for(a))
        return dict(self.meta, success=a.outcome == 'assembled', outcome=a.outcome,
                    reason=a.reason, final_state=a.state_name,
                    start_time_s=round(self.t0 or 0.0, 6), end_time_s=round(self.t or 0.0, 6),
                    total_time_s=round((self.t or 0.0) - (self.t0 or 0.0), 3),
                    figures=figures)

    @staticmethod
    def hold(sense: Sense) -> Command:
        """Return the command before a run starts or after it ended: hold at the robot."""
        return Command(pose=np.array(sense.pose, float))
