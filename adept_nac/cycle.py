"""The controller cycle (pure): mode dispatch, safe hold, stale sensor, bumpless switches.

One ControllerCycle is nac_controller's whole state; the node only converts messages and
parameters, and the closed-loop rigs run the same object, so the two cannot drift apart.
Inputs between cycles (targets, gains, mode, enable) are queued and applied at the start of
the next cycle, never mid-cycle. Modes: 'pd' (joint PD to a target), 'nac' (eq. 4.5),
'nac_original' (eq. 4.1), 'ifc' (eq. 5.1), 'raw' (robot identification: an actuator-space
PD with the experiment's efforts, no compensation or motor correction; RawSettings).
"""

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from adept_common.robot import RobotModel, RobotModelError
from adept_common.small_vectors import any_true, clip, finite_array
from adept_nac.admittance import (AdmittanceController, AdmittanceGains, ForceOverride,
                                  MODES as ADMITTANCE_MODES)
from adept_nac.attractor import AttractorTrack
from adept_nac.control import (actuator_command, IdentifiedParams, JointPd, PdGains,
                               RawSettings, ServoCheck)

MODES = ('pd',) + ADMITTANCE_MODES + ('raw',)
SENSORLESS_MODES = ('pd', 'raw')       # no sensed wrench in the law: no safe hold
# No wrench for 20 ms of sim time (realtime mode): the sensor is stale, safe hold.
STALE_WRENCH_NS = 20_000_000
# Finite but absurd inputs are clamped (and counted): an attractor velocity beyond these
# (m/s, m/s, m/s, rad/s: several times the robot's own top speeds), a sensed wrench beyond
# these (N, N, N, N m: far past the JR3's range; only a foreign publisher sends more).
MAX_ATTRACTOR_VELOCITY = np.array([2.0, 2.0, 1.0, 10.0])
MAX_SENSED_WRENCH = np.array([2000.0, 2000.0, 2000.0, 200.0])


@dataclass
class CycleOutput:
    """What one cycle produced: actuator commands, the state to report, f_vir, log lines."""

    command: np.ndarray
    state: np.ndarray
    f_vir: Optional[np.ndarray] = None
    events: list = field(default_factory=list)


class ControllerCycle:
    """NAC (eq. 4.5; 4.1), IFC (eq. 5.1) or joint PD, with the motor corrections of 3.1.3."""

    def __init__(self, model: RobotModel, ident: IdentifiedParams, *, pd_gains: PdGains,
                 admittance_gains: AdmittanceGains, dt_s: float, mode: str = 'nac',
                 stale_ns: int = STALE_WRENCH_NS) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}; got '{mode}'")
        self.model = model
        self.ident = ident
        self.dt_s = float(dt_s)
        self.mode = mode
        self.stale_ns = int(stale_ns)
        self.servo_check = ServoCheck(model, self.dt_s)
        self.check_pd_gains(pd_gains)
        self.pd = JointPd(pd_gains, self.dt_s)
        self.admittance = AdmittanceController(model, ident, admittance_gains, dt_s=self.dt_s,
                                               mode=mode if mode in ADMITTANCE_MODES
                                               else 'nac', servo_check=self.servo_check)
        self.raw_pd = JointPd(pd_gains, self.dt_s)    # raw mode: on actuator positions
        self.raw = RawSettings()
        self.raw_sine_start_ns = 0
        self.pending_raw = None
        self.track = AttractorTrack()
        self.pending_targets = []        # (activation ns, pose, joint target or None)
        self.pending_mode = None
        self.pending_gains = None
        self.pending_admittance = None
        self.pending_enable = None
        self.attractor = None            # the attractor pose of the last cycle
        self.now_ns = 0
        self.enabled = True
        self.safe_hold = False
        self.last_wrench_ns = None
        self.cycles = 0
        self.distance_clamps = 0
        self.model_limit_stops = 0      # cycles the admittance model stopped at its reach
        self.wrench_clamps = 0
        self.attractor_clamps = 0        # attractors moved onto the workspace
        self.force_clamps = 0            # force commands beyond the wrench limits
        self.velocity_clamps = 0         # attractor velocities beyond MAX_ATTRACTOR_VELOCITY
        self.sensed_clamps = 0           # sensed wrenches beyond MAX_SENSED_WRENCH
        self.nonfinite_commands = 0      # cycles whose command was not finite (zeroed)
        self.saturated_cycles = 0
        self.stale_cycles = 0

    # --- inputs between cycles -----------------------------------------------------------
    def request_mode(self, mode: str) -> None:
        """Switch law at the next cycle (bumpless: from the robot's state)."""
        if mode not in MODES:
            raise ValueError(f"unknown mode '{mode}'; available: {', '.join(MODES)}")
        self.pending_mode = mode if mode != self.mode else None

    def check_pd_gains(self, gains: PdGains) -> None:
        """Refuse PD gains whose servo on the robot diverges (ControlConfigError)."""
        self.servo_check.check(gains.kp, gains.kd)

    def request_gains(self, gains: PdGains) -> None:
        """Swap in new PD gains at the next cycle (ControlConfigError: unstable)."""
        self.check_pd_gains(gains)
        self.pending_gains = gains

    def request_admittance(self, gains: AdmittanceGains) -> None:
        """Swap in new admittance gains at the next cycle (ControlConfigError: unstable)."""
        self.admittance.check_gains(gains)
        self.pending_admittance = gains

    def request_raw(self, settings: RawSettings) -> None:
        """Swap in new raw-mode settings at the next cycle (a new sine starts at phase 0)."""
        self.pending_raw = settings

    def request_enable(self, enabled: bool) -> None:
        """Disable (zero effort, thesis ACCEPT) or enable (bumpless) from the next cycle."""
        self.pending_enable = bool(enabled) if bool(enabled) != self.enabled else None

    def ik(self, pose) -> np.ndarray:
        """Joint target of a tip pose on the current elbow (RobotModelError if unreachable)."""
        sign = 1.0
        if self.pd.reference is not None:
            sign = 1.0 if self.pd.reference[1] >= 0.0 else -1.0
        return self.model.inverse_kinematics(np.asarray(pose, float), elbow_sign=sign)

    def push_attractor(self, stamp_ns: int, pose) -> Optional[str]:
        """Queue an attractor pose; return a refusal reason (pd needs a reachable pose)."""
        pose, clamped = self.model.clamp_to_workspace(pose)
        if clamped:                 # finite but absurd (e.g. 1e9 m): onto the workspace
            self.attractor_clamps += 1
        try:
            target = self.ik(pose)
        except RobotModelError as error:
            if self.mode == 'pd':
                return f'attractor unreachable: {error}'
            target = None      # fine for an attractor (e.g. below a surface), not for pd
        self.pending_targets.append((int(stamp_ns), pose, target))
        self.track.push(stamp_ns, 'pose', pose, now_ns=self.now_ns)
        return None

    def push_velocity(self, stamp_ns: int, velocity) -> None:
        """Queue an attractor velocity (x, y, z, yaw rate), clamped to a sane speed."""
        velocity = np.asarray(velocity, float)
        if np.any(np.abs(velocity) > MAX_ATTRACTOR_VELOCITY):
            self.velocity_clamps += 1
            velocity = np.clip(velocity, -MAX_ATTRACTOR_VELOCITY, MAX_ATTRACTOR_VELOCITY)
        self.track.push(stamp_ns, 'velocity', velocity, now_ns=self.now_ns)

    def push_force(self, stamp_ns: int, override: ForceOverride) -> None:
        """Queue a per-axis force override (clamped to the admittance's wrench limits)."""
        limit = np.asarray(self.admittance.gains.max_wrench, float)
        wrench = np.asarray(override.wrench, float)
        over = override.selection & (np.abs(wrench) > limit)
        if np.any(over):
            self.force_clamps += 1
            override = ForceOverride(override.selection, np.clip(wrench, -limit, limit))
        self.track.push(stamp_ns, 'force', override, now_ns=self.now_ns)

    def push_joint_target(self, stamp_ns: int, q_target) -> Optional[str]:
        """Queue a joint target; return a refusal reason (outside the limits)."""
        q_target = np.asarray(q_target, float)
        if not self.model.within_limits(q_target):
            return f'joint target {np.round(q_target, 4).tolist()} outside the limits'
        pose = self.model.forward_kinematics(q_target)
        self.pending_targets.append((int(stamp_ns), pose, q_target))
        self.track.push(stamp_ns, 'pose', pose, now_ns=self.now_ns)
        return None

    def wrench_arrived(self, stamp_ns: int) -> None:
        """Note a wrench's stamp (stale detection)."""
        self.last_wrench_ns = int(stamp_ns)

    def is_stale(self, stamp_ns: int) -> bool:
        """Whether the sensor has been silent too long for the step stamped stamp_ns."""
        return self.mode not in SENSORLESS_MODES and self.last_wrench_ns is not None \
            and stamp_ns - self.last_wrench_ns > self.stale_ns

    # --- one cycle ------------------------------------------------------------------------
    def step(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray, f_env: np.ndarray, *,
             tared: bool = True, stale: bool = False) -> CycleOutput:
        """One control cycle on the sensed state of the step stamped stamp_ns."""
        events = []
        if stamp_ns < self.now_ns:
            # Sim time went back: the simulator was reset. Restart at the robot and forget the
            # commands of the old timeline.
            events.append('sim time went back (simulator reset): holding at the robot')
            self.track = AttractorTrack()
            self.pending_targets = []
            self.admittance.reset(q)
            self.pd.reset(q)
        if stale:
            self.stale_cycles += 1
        self.now_ns = int(stamp_ns)
        self._apply_pending(q, stamp_ns, events)
        due = [t for t in self.pending_targets if t[0] <= stamp_ns]
        if due:
            joint_target = due[-1][2]
            if joint_target is not None:
                self.pd.set_target(joint_target)
                self.raw_pd.set_target(self.model.coupling.actuator_positions(joint_target))
            self.pending_targets = [t for t in self.pending_targets if t[0] > stamp_ns]
        self.attractor, attractor_velocity, override = self.track.at(stamp_ns)
        f_env = np.asarray(f_env, float)
        if any_true(np.abs(f_env) > MAX_SENSED_WRENCH):
            self.sensed_clamps += 1
            f_env = clip(f_env, -MAX_SENSED_WRENCH, MAX_SENSED_WRENCH)
        self.cycles += 1
        if not self.enabled:
            return CycleOutput(np.zeros(4), np.asarray(q, float), events=events)
        hold = self.mode not in SENSORLESS_MODES and (stale or not tared)
        if self.safe_hold != hold:
            self.safe_hold = hold
            events.append('safe hold: sensor stale or not tared; model frozen at the robot, '
                          'attractor ignored' if hold else
                          'safe hold released: fresh, tared sensor data')
        f_vir = None
        if self.mode == 'raw':
            command = self._raw_command(stamp_ns, q, qd)
            if any_true(np.abs(command) >= self.ident.command_limit):
                self.saturated_cycles += 1
            return CycleOutput(command, np.asarray(q, float), events=events)
        if self.mode == 'pd':
            tau_joint, friction_ff = self.pd.update(q, qd), None
            state = self.pd.reference
        elif hold:
            self.admittance.reset(q)                  # the model stays on the robot
            tau_joint, friction_ff = -self.admittance.gains.kv * qd, None
            state = np.asarray(q, float)
        else:
            tau_joint, friction_ff, info = self.admittance.update(
                q, qd, self.attractor, attractor_velocity, f_env, override)
            self.distance_clamps += info.distance_clamped
            self.wrench_clamps += info.wrench_clamped
            self.model_limit_stops += info.model_limited
            state = self.admittance.theta
            f_vir = info.f_vir
        command = actuator_command(tau_joint, self.model.coupling, self.ident,
                                   friction_ff=friction_ff)
        if not finite_array(command):
            # The last line of defence: no input above should get here, none may pass.
            self.nonfinite_commands += 1
            events.append('non-finite command zeroed (model restarted at the robot)')
            self.admittance.reset(q)
            command = np.zeros(4)
        if any_true(np.abs(command) >= self.ident.command_limit):
            self.saturated_cycles += 1
        return CycleOutput(command, state, f_vir, events)

    def _raw_command(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Raw mode: actuator-space PD + constant effort + Coulomb feed-forward, clipped."""
        coupling, raw, pd = self.model.coupling, self.raw, self.raw_pd
        psi, psi_dot = coupling.actuator_positions(q), coupling.actuator_positions(qd)
        sine = sine_rate = np.zeros(4)
        if raw.sine_frequency_hz > 0.0:
            omega = 2.0 * math.pi * raw.sine_frequency_hz
            phase = omega * (stamp_ns - self.raw_sine_start_ns) * 1e-9
            amplitude = np.asarray(raw.sine_amplitude)
            sine, sine_rate = amplitude * math.sin(phase), amplitude * omega * math.cos(phase)
        before = pd.reference.copy()
        # The sine rides on the reference: the PD tracks reference + A sin(w t).
        effort = pd.update(psi - sine, psi_dot - sine_rate)
        velocity_ref = (pd.reference - before) / self.dt_s + sine_rate
        free = ~np.asarray(raw.servo)
        if free.any():
            # An actuator without servo: its reference and target follow it and its
            # integral stays empty, so servoing it again holds it where it is (bumpless).
            pd.reference = np.where(free, psi, pd.reference)
            pd.target = np.where(free, psi, pd.target)
            pd.integral = np.where(free, 0.0, pd.integral)
        command = np.where(raw.servo, effort, 0.0) + np.asarray(raw.effort) \
            + np.asarray(raw.coulomb_ff) * np.sign(velocity_ref)
        return np.clip(command, -self.ident.command_limit, self.ident.command_limit)

    def _apply_pending(self, q: np.ndarray, stamp_ns: int, events: list) -> None:
        """Swap in new gains or a new mode between cycles; a mode switch is bumpless."""
        if self.pd.reference is None:
            self.pd.reset(q)
        if self.raw_pd.reference is None:
            self.raw_pd.reset(self.model.coupling.actuator_positions(q))
        if self.pending_raw is not None:
            self.raw, self.pending_raw = self.pending_raw, None
            self.raw_sine_start_ns = int(stamp_ns)
        if not self.track.ready:
            self.track.hold(self.model.forward_kinematics(q), stamp_ns)  # hold at the robot
        if self.pending_enable is not None:
            self.enabled, self.pending_enable = self.pending_enable, None
            if self.enabled:          # bumpless: model and attractor restart at the robot
                self.track.hold(self.model.forward_kinematics(q), stamp_ns)
                self.track.override = ForceOverride.none()
                self.admittance.reset(q)
                self.pd.reset(q)
            events.append('enabled' if self.enabled else 'disabled: zero effort until enabled')
        if self.pending_gains is not None:
            self.pd.gains, self.pending_gains = self.pending_gains, None
            self.raw_pd.gains = self.pd.gains
        if self.pending_admittance is not None:
            self.admittance.gains, self.pending_admittance = self.pending_admittance, None
        if self.pending_mode is not None:
            mode, self.pending_mode = self.pending_mode, None
            if mode == 'pd':
                self.pd.reset(q)          # holds q unless the attractor is reachable
                try:
                    self.pd.set_target(self.ik(self.track.at(stamp_ns)[0]))
                except RobotModelError:
                    pass
            elif mode == 'raw':
                self.raw_pd.reset(self.model.coupling.actuator_positions(q))
                self.raw_sine_start_ns = int(stamp_ns)
            else:
                self.admittance.set_mode(mode, q)
            self.mode = mode
            events.append(f'mode {mode} (bumpless: started from the robot state)')
