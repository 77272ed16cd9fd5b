"""The supervisor's core (pure): one assembly at a time, from start request to result.

Lifecycle: IDLE -> CONFIGURING (the controller's mode and the RCC set as the assembly's
parameters ask) -> RUNNING (the automaton ticked on every synchronised step) -> FINISHED,
with the result published at the start (outcome null) and at the end. Readiness comes from
declared inputs (the fixture on /scene/task, the controller's latched /nac/mode, sensed data
of one step, the sensor's tare), never from another node's diagnostics. What to send: the
CommandThrottle sends the controller a command only when it differs from what the controller
extrapolates. The assembly_supervisor node and the offline rig run this same object.
"""

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from adept_common.small_vectors import all_true, finite_array
from adept_common.timebase import NANOSECONDS as NS
from assembly_supervisor.automaton import Command, Sense
from assembly_supervisor.spec import CONTROLLERS

# Re-send the attractor when the controller's extrapolation drifts past these (m, rad; on
# the spring axes only) or the velocity changes by more (m/s, rad/s): a straight segment
# is one message, a spiral some tens per second.
POSE_TOLERANCE = 5e-5
VELOCITY_TOLERANCE = 2e-3
# Sensed data older than this (wall time) do not count as a live graph for a start.
FRESH_DATA_S = 1.0
# A running assembly whose sensed data stop for this long (wall time) has lost its graph.
STALL_S = 5.0
# A running assembly whose sim time advanced less than this share of the wall time over
# STALL_WINDOW_S has a stalled graph (lockstep with a dead node crawls at one step per
# lockstep timeout): it fails on wall time, not on its sim-time timeouts.
STALL_WINDOW_S = 10.0
MIN_SIM_RATE = 0.01
# The sensed streams and who publishes them: a running assembly whose one stream stops for
# STALL_S while the other goes on names the silent node.
STREAMS = {'joints': '/joint_states (adept_sim)', 'wrench': '/ft_sensor/wrench (ft_sensor)'}
# nac_controller missing from the graph this long (wall) fails a running assembly (discovery
# can miss a node for a moment).
CONTROLLER_GONE_S = 2.0
# nac_controller reports on /diagnostics every wall second: silent this long, it is gone
# (discovery keeps a SIGKILLed node listed for its lease, ~20 s).
CONTROLLER_SILENT_S = 5.0
# The controller and the RCC must be configured within this (wall time) of a start.
CONFIGURE_TIMEOUT_S = 10.0
IDLE, CONFIGURING, RUNNING, FINISHED = 'IDLE', 'CONFIGURING', 'RUNNING', 'FINISHED'
CONFIGURED = {'rcc': 'RCC', 'controller': 'controller mode and gains'}


class CommandThrottle:
    """Decide which commands the controller needs (stamped lead_ns ahead of their step)."""

    def __init__(self, lead_ns: int, *, pose_tolerance: float = POSE_TOLERANCE,
                 velocity_tolerance: float = VELOCITY_TOLERANCE) -> None:
        self.lead_ns = int(lead_ns)
        self.pose_tolerance = pose_tolerance
        self.velocity_tolerance = velocity_tolerance
        self.sent = None                 # (at_ns, Command) last sent
        self.sent_count = 0
        self.skipped = 0

    def reset(self) -> None:
        """Forget what was sent (a new run, a simulator reset)."""
        self.sent = None

    def decide(self, stamp_ns: int, command: Command) -> Optional[int]:
        """Return the stamp to send command at, or None when the controller has it already."""
        if self.sent is not None:
            sent_ns, sent = self.sent
            spring = np.isnan(command.force)
            # Cheapest first; the drift only when everything else is the same.
            if sent.enabled == command.enabled \
                    and np.isnan(sent.force).tolist() == spring.tolist() \
                    and _same_forces(sent.force, command.force, spring) \
                    and all_true(np.abs(sent.velocity - command.velocity)
                                 < self.velocity_tolerance) \
                    and all_true(np.abs(sent.at((stamp_ns + self.lead_ns - sent_ns) / NS)
                                        - command.pose)[spring] < self.pose_tolerance):
                self.skipped += 1
                return None
        at_ns = stamp_ns + self.lead_ns
        self.sent = (at_ns, command)
        self.sent_count += 1
        return at_ns


def _same_forces(a: np.ndarray, b: np.ndarray, spring: np.ndarray) -> bool:
    """Whether two force overrides with NaN (spring) on the same axes are the same.

    np.allclose(np.nan_to_num(a), np.nan_to_num(b)) with its default tolerances; once per
    tick, so the finite case (every override a behaviour gives) skips their general paths.
    """
    a, b = np.where(spring, 0.0, a), np.where(spring, 0.0, b)
    if not (finite_array(a) and finite_array(b)):
        return bool(np.allclose(np.nan_to_num(a), np.nan_to_num(b)))
    return all_true(np.abs(a - b) <= 1e-8 + 1e-5 * np.abs(b))


@dataclass
class Actions:
    """What the node must do after one call into the core."""

    results: list = field(default_factory=list)     # result dicts to publish, in order
    records: list = field(default_factory=list)     # TransitionRecords (/assembly/events)
    state: Optional[str] = None                     # new /assembly/state
    command: Optional[tuple] = None                 # (at_ns, Command) for the controller
    enable: Optional[bool] = None                   # /nac/enable
    gripper: Optional[bool] = None                  # /adept_sim/gripper
    configure: Optional[dict] = None                # {'mode': ..., 'rcc_locked': ...}
    log: list = field(default_factory=list)         # (level 'info'|'warning'|'error', text)


class SupervisorCore:
    """One assembly at a time: readiness, configuration, ticks, throttled commands, result."""

    def __init__(self, *, lead_ns: int) -> None:
        self.throttle = CommandThrottle(lead_ns)
        self.phase = IDLE
        self.task = None                 # the fixture adept_sim reports (a task object)
        self.controller_mode = None      # from /nac/mode
        self.controller_alive = True     # nac_controller in the ROS graph (the node tells)
        self.controller_unsubscribed = ()   # our command topics it does not read (the node)
        self.controller_missing_since = None
        self.progress = None             # (wall, sim time) where the stall window began
        self.sensor_tared = False
        self.last_sense = None
        self.last_sense_wall = None
        self.last_arrival = {}           # stream (STREAMS) -> wall time of its last message
        self.breakaway = ''              # why adept_sim's break-away device tripped ('': not)
        self.clock_publishers = 1        # /clock publishers in the domain (the node counts)
        self.run = None                  # the AssemblyRun (current or last)
        self.pending = None              # (AssemblyRun, params) while configuring
        self.pending_settings = {}       # and the controller's gains for it
        self.rcc_configured = False
        self.controller_configured = False
        self.configure_since = None
        self.gripper = None
        self.runs = 0
        self.ticks = 0
        self.last_outcome = ''

    @property
    def running(self) -> bool:
        """Whether an assembly is configuring or running."""
        return self.phase in (CONFIGURING, RUNNING)

    @property
    def state_name(self) -> str:
        """The discrete state to report (/assembly/state)."""
        if self.phase == CONFIGURING:
            return 'CONFIGURING'
        return self.run.state if self.run is not None and self.phase != IDLE else IDLE

    # --- start ---------------------------------------------------------------------------
    def not_ready(self, name: str, now_wall: float) -> str:
        """Return the reason an assembly `name` cannot start now ('' when it can)."""
        if self.running:
            task = (self.pending or (self.run,))[0].meta['task']
            return f'an assembly is running ({task})'
        if self.task is None or self.task.name != name:
            have = f'a {self.task.name} fixture' if self.task is not None else 'no fixture'
            return (f'adept_sim reports {have}, not {name} (set its task parameter to '
                    f'{name} and call /adept_sim/reset)')
        if self.breakaway:
            return (f'the break-away device has tripped ({self.breakaway}): call '
                    '/adept_sim/reset to re-attach the end-effector')
        if self.last_sense_wall is None or now_wall - self.last_sense_wall > FRESH_DATA_S:
            return 'no joint states and wrench of the same step lately (is the graph up?)'
        if not self.sensor_tared:
            return 'the force sensor is not tared yet'
        if self.controller_mode is None:
            return 'no controller: nothing on /nac/mode (is nac_controller running?)'
        if not self.controller_alive:
            return 'no controller: nac_controller is not in the ROS graph (it exited?)'
        if self.controller_unsubscribed:
            return (f"nac_controller does not subscribe {', '.join(self.controller_unsubscribed)}"
                    " (remapped on one side only?): the assembly's commands would not reach it")
        return ''

    def request_start(self, run, params, now_wall: float, *, settings: dict = None) -> Actions:
        """Accept a start (readiness checked by the caller): configure, then run.

        settings: the controller's gains for this assembly (nac_controller parameter names),
        set with its mode in one atomic call.
        """
        if params.controller not in CONTROLLERS:
            raise ValueError(f'controller {params.controller} is not one of {CONTROLLERS}')
        self.pending = (run, params)
        self.pending_settings = dict(settings or {})
        self.phase = CONFIGURING
        self.rcc_configured = False
        self.controller_configured = False
        self.configure_since = now_wall
        actions = Actions(state='CONFIGURING')
        actions.configure = {'mode': params.controller, 'rcc_locked': params.rcc == 'locked',
                             'settings': dict(settings or {})}
        actions.enable = True
        return actions

    def configured(self, what: str, ok: bool, message: str = '') -> Actions:
        """Note the end of a configuration call ('rcc' or 'mode'); a failure fails the start."""
        if what not in CONFIGURED:
            raise ValueError(f"configured() takes 'rcc' or 'mode', not '{what}'")
        actions = Actions()
        if self.phase != CONFIGURING:
            return actions
        if not ok:
            return self._fail_pending(f'could not set the {CONFIGURED[what]}: {message}')
        if what == 'rcc':
            self.rcc_configured = True
        else:
            self.controller_configured = True
        return actions

    def _fail_pending(self, reason: str) -> Actions:
        run, _ = self.pending
        self.pending = None
        self.run = run
        self.phase = FINISHED
        run.fail(reason)
        return self._finished(Actions(state=self.state_name))

    def _configuration_done(self) -> bool:
        run, params = self.pending
        return self.rcc_configured and self.controller_configured \
            and self.controller_mode == params.controller

    # --- every step ----------------------------------------------------------------------
    @property
    def ticking(self) -> bool:
        """Whether step() looks at the pose and wrench: an assembly configuring or running."""
        return self.phase in (CONFIGURING, RUNNING)

    def step(self, stamp_ns: int, pose: np.ndarray, wrench: np.ndarray,
             now_wall: float, tilt: np.ndarray = None) -> Actions:
        """One synchronised step of sensed data (TCP pose, wrench x, y, z, yaw moment).

        tilt: (Mx, My) about the tool point (RobotModel.tool_tilt), when the caller has them.
        While not ticking, pose and wrench may be None: the step only keeps the time.
        """
        actions = Actions()
        sense = Sense(t=stamp_ns / NS, pose=pose, wrench=wrench,
                      tilt=np.zeros(2) if tilt is None else np.asarray(tilt, float))
        if self.last_sense is not None and sense.t < self.last_sense.t:
            if self.phase == CONFIGURING and self.clock_publishers <= 1:
                # A reset before the run began (a start accepted before the reset's steps
                # arrived): configure again for the new world; nothing of the run has ticked.
                run, params = self.pending
                actions = self.request_start(run, params, now_wall,
                                             settings=self.pending_settings)
            else:
                self._world_restarted(actions)
        self.last_sense = sense
        self.last_sense_wall = now_wall
        if self.phase == CONFIGURING:
            if not self._configuration_done():
                if now_wall - self.configure_since > CONFIGURE_TIMEOUT_S:
                    run, params = self.pending
                    if not self.rcc_configured:
                        what = 'the RCC was not set'
                    elif not self.controller_configured:
                        what = 'the controller did not take its gains'
                    else:
                        what = (f'the controller did not switch to {params.controller} '
                                f'(mode {self.controller_mode})')
                    return self._fail_pending(f'{what} within {CONFIGURE_TIMEOUT_S:g} s')
                return actions
            self.run, _ = self.pending
            self.pending = None
            self.phase = RUNNING
            self.throttle.reset()
            self.gripper = None
            self.runs += 1
            self.run.start(sense)
            # The start result first: a per-assembly recorder opens its file on it.
            actions.results.append(self.run.result())
            actions.records.extend(self.run.automaton.history)
            actions.state = self.state_name
        if self.phase != RUNNING:
            return actions
        command, records = self.run.tick(sense)
        self.ticks += 1
        actions.records.extend(records)
        if records:
            actions.state = self.state_name
        self._send(stamp_ns, command, actions)
        if self.run.finished:
            self._finished(actions)
        return actions

    def _send(self, stamp_ns: int, command: Command, actions: Actions) -> None:
        if command.gripper is not None and command.gripper != self.gripper:
            self.gripper = command.gripper
            actions.gripper = command.gripper
        previous = self.throttle.sent
        at_ns = self.throttle.decide(stamp_ns, command)
        if at_ns is None:
            return
        actions.command = (at_ns, command)
        if previous is None or previous[1].enabled != command.enabled:
            actions.enable = command.enabled

    def _finished(self, actions: Actions) -> Actions:
        self.phase = FINISHED
        result = self.run.result()
        self.last_outcome = result['outcome']
        actions.results.append(result)
        actions.state = self.state_name
        reason = f": {result['reason']}" if result['reason'] else ''
        line = f"assembly {result['task']} {result['outcome']} in " \
            f"{result['total_time_s']} s (sim){reason}"
        actions.log.append(('info' if result['success'] else 'warning', line))
        return actions

    # --- ends ------------------------------------------------------------------------------
    def abort(self, reason: str) -> Actions:
        """Stop the running assembly with outcome 'aborted' (the robot holds)."""
        if self.phase == CONFIGURING:
            run, _ = self.pending
            self.pending = None
            self.run = run
            run.abort(reason)
            return self._finished(Actions())
        if self.phase != RUNNING:
            return Actions()
        self.run.abort(reason)
        return self._finished(Actions())

    def fail(self, reason: str) -> Actions:
        """End the running assembly as 'failed' with the reason (the graph broke down)."""
        if self.phase == CONFIGURING:
            return self._fail_pending(reason)
        if self.phase != RUNNING:
            return Actions()
        self.run.fail(reason)
        return self._finished(Actions())

    def gripper_changed(self, closed: bool) -> Actions:
        """adept_sim reports its gripper; a release nobody here asked for ends the run."""
        if self.running and not closed and self.gripper is not False:
            state = self.state_name
            return self.fail(f'the part was released by a /adept_sim/gripper call from outside '
                             f'the supervisor during the assembly (in {state})')
        return Actions()

    def breakaway_changed(self, cause: str) -> Actions:
        """adept_sim reports its break-away device ('' engaged, else why it tripped)."""
        self.breakaway = cause
        if cause and self.running:
            return self.fail(f'the break-away device tripped ({cause}) in {self.state_name}: '
                             'the end-effector disengaged')
        return Actions()

    def arrived(self, stream: str, now_wall: float) -> None:
        """Note a message of a sensed stream ('joints' or 'wrench'), valid or not."""
        self.last_arrival[stream] = now_wall

    def watchdog(self, now_wall: float) -> Actions:
        """Fail a running assembly whose graph stopped or stalled (wall time).

        Sensed data stopped for STALL_S (naming the silent stream when the other goes on);
        nac_controller gone from the graph; or sim time advancing at less than MIN_SIM_RATE
        of the wall time over STALL_WINDOW_S.
        """
        if not self.running:
            self.progress = None
            return Actions()
        if self.phase == RUNNING and self.last_sense_wall is not None \
                and now_wall - self.last_sense_wall > STALL_S:
            silent = [STREAMS[name] for name in STREAMS
                      if now_wall - self.last_arrival.get(name, -math.inf) > STALL_S]
            if len(silent) == 1:
                return self.fail(f'no {silent[0]} for {STALL_S:g} s while the other sensed '
                                 'stream goes on (that node stopped?)')
            return self.fail(f'no sensed data for {STALL_S:g} s (the graph stopped)')
        if self.controller_alive:
            self.controller_missing_since = None
        elif self.controller_missing_since is None:
            self.controller_missing_since = now_wall
        elif now_wall - self.controller_missing_since >= CONTROLLER_GONE_S:
            return self.fail('nac_controller stopped during the assembly (gone from the ROS '
                             'graph, or silent on /diagnostics)')
        sim_now = self.last_sense.t if self.last_sense is not None else 0.0
        if self.progress is None:
            self.progress = (now_wall, sim_now)
        elif now_wall - self.progress[0] >= STALL_WINDOW_S:
            advanced = sim_now - self.progress[1]
            if self.phase == RUNNING and advanced < MIN_SIM_RATE * (now_wall - self.progress[0]):
                return self.fail(f'the graph stalled: {advanced:.3f} s of sim time in '
                                 f'{now_wall - self.progress[0]:.0f} s of wall time (a node '
                                 'died or hangs?)')
            self.progress = (now_wall, sim_now)
        return Actions()

    def _world_restarted(self, actions: Actions) -> None:
        """End the run on a simulator reset (failed if still going), re-enable, idle."""
        if self.phase in (CONFIGURING, RUNNING):
            cause = 'adept_sim reset' if self.clock_publishers <= 1 else (
                f'{self.clock_publishers} /clock publishers in this ROS domain: another '
                'simulator runs here (give each graph its own ROS_DOMAIN_ID)')
            ended = self.fail(f'sim time went backwards ({cause}) during the assembly')
            actions.results.extend(ended.results)
            actions.log.extend(ended.log)
        if self.run is not None or self.phase != IDLE:
            self.phase = IDLE
            self.throttle.reset()
            actions.enable = True
            actions.state = IDLE
