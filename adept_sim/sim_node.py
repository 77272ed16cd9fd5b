"""adept_sim: the PyBullet AdeptOne as a ROS 2 node.

Publishes /clock, /joint_states and /ft_sensor/raw; applies actuator effort commands from
/joint_commands through the command gate (adept_sim.gate). Clock modes (DESIGN.md "Time and
execution"):
- lockstep: publish the state of step k, wait for the command stamped k, then step. A command
  that does not arrive within lockstep_timeout_s is a miss: the last valid command is held
  for at most command_hold_steps steps, then the safe stop (zero effort, joints braked).
- realtime: paced to the wall clock by a deadline loop, zero-order hold on the last command.
The fixture is whichever registered assembly `task` names (adept_common.registry), drawn
from `seed` with its `<task>.*` variants, rebuilt on /adept_sim/reset.
"""

import json
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker, MarkerArray

from adept_common import registry
from adept_common.frames import BASE_FRAME, SENSOR_FRAME
from adept_common.params import ParamError
from adept_common.resources import resolve
from adept_common.robot import HOME_Q, JOINT_NAMES, RobotModel
from adept_common.ros.fast_cdr import clock_layout, joint_state_layout, wrench_stamped_layout
from adept_common.ros.intra_process import lockstep_publisher, lockstep_subscription
from adept_common.ros.messages import arm_values, joint_order, stamp_to_ns
from adept_common.ros.node import (accept, describe, diagnostic_status, publish_diagnostics,
                                   refuse, run_node, STOP_GIVE_UP_S)
from adept_common.ros.params import declare_param_set, param_set_values
from adept_common.ros.qos import LATCHED_QOS
from adept_common.small_vectors import finite_array
from adept_common.timebase import seconds_to_ns, split_ns
from adept_sim.fixtures import FixtureError
from adept_sim.gate import CLOCK_MODES, CommandGate, LOCKSTEP
from adept_sim.hand import Hand, HandError
from adept_sim.parts import PEG
from adept_sim.plant import load_plant
from adept_sim.scene import robot_shapes
from adept_sim.world import AdeptWorld, WorldError

SEED_LIMIT = 2**31 - 1


class SimNode(Node):
    """The simulated robot: world, clock, command intake, services, diagnostics."""

    def __init__(self, *, intra_process=None, **kwargs) -> None:
        super().__init__('adept_sim', **kwargs)
        p = self.declare_parameter
        p('clock_mode', LOCKSTEP, describe("'lockstep' (deterministic) or 'realtime'"))
        p('dt_s', 0.001, describe('control and physics period (s)', read_only=True,
                                  low=1e-4, high=0.01))
        p('substeps', 1, describe('physics sub-steps per period', read_only=True, low=1,
                                  high=20, integer=True))
        p('solver_iterations', 100, describe('Bullet solver iterations', read_only=True,
                                             low=10, high=1000, integer=True))
        # Generous: on a loaded 2-core machine a command can take tens of ms, and every miss
        # makes a lockstep run depart from its seed's trajectory.
        p('lockstep_timeout_s', 0.25, describe('wall time to wait for a command (lockstep)',
                                               low=0.001, high=10.0))
        p('command_hold_steps', 20, describe('steps a missing command is held before the '
                                             'safe stop', low=0, high=1_000_000, integer=True))
        # 100 Hz by default (gazebo_ros: 10 Hz): lockstep nodes act on message stamps, and a
        # 1 kHz /clock costs every use_sim_time node a callback per step (bench/lockstep.py).
        p('clock_period_steps', 10, describe('publish /clock every N steps', low=1, high=1000,
                                             integer=True))
        p('plant_file', 'config/plant.yaml', describe('plant ground truth', read_only=True))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        p('initial_joint_positions', list(HOME_Q),
          describe('joints at start and reset (rad, rad, m, rad)', read_only=True))
        p('seed', 0, describe('the trial seed: draws the task (its own stream); applied at '
                              'start and on /adept_sim/reset', low=0, high=SEED_LIMIT,
                              integer=True))
        p('gui', False, describe('open the PyBullet GUI', read_only=True))
        p('plate', Parameter.Type.DOUBLE_ARRAY,
          describe('a rigid plate to press on: [x, y, top z, half x, half y, half thickness] '
                   '(m, base frame); unset: none', read_only=True))
        self.tasks = registry.names()
        p('task', '', describe(f"fixture: '' (none) or one of {', '.join(self.tasks)}; "
                               'applied at start and on /adept_sim/reset'))
        self.fixture_specs = {name: registry.fixture(name) for name in self.tasks}
        for name, spec in self.fixture_specs.items():
            declare_param_set(self, f'{name}.', spec.params,
                              context=f'{name} fixture (applied at the next reset)')
        p('markers_period_steps', 33, describe('publish /scene/markers every N steps (33: '
                                               'about 30 Hz of sim time; 0: never)', low=0,
                                               high=100000, integer=True))
        p('diagnostics_period_s', 1.0, describe('wall period of /diagnostics', read_only=True,
                                                low=0.05, high=60.0))
        clock_mode = self.get_parameter('clock_mode').value
        if clock_mode not in CLOCK_MODES:
            raise ValueError(f"clock_mode must be one of {', '.join(CLOCK_MODES)}; got "
                             f"'{clock_mode}'")
        self.gate = CommandGate(hold_steps=self.get_parameter('command_hold_steps').value,
                                clock_mode=clock_mode)
        self.timeout_s = self.get_parameter('lockstep_timeout_s').value
        self.clock_period = self.get_parameter('clock_period_steps').value
        self.initial_q = np.array(self.get_parameter('initial_joint_positions').value, float)
        if self.initial_q.shape != (4,):
            raise ValueError('initial_joint_positions needs 4 values')
        self.urdf = resolve(self.get_parameter('urdf_file').value)
        self.model = RobotModel.from_file(self.urdf)
        self.plant = load_plant(resolve(self.get_parameter('plant_file').value))
        limits = self.plant.breakaway
        p('breakaway_tangential_force_n', limits.tangential_force_n,
          describe('the break-away device disengages above this tangential force (N; 0: '
                   'never); default from plant_file', low=0.0, high=10000.0))
        p('breakaway_bending_moment_nm', limits.bending_moment_nm,
          describe('... or above this bending moment about it (N m; 0: never)', low=0.0,
                   high=1000.0))
        self.world = None
        self.fixture = None
        self.task = self._task_from({})
        self.task_pub = self.create_publisher(String, '/scene/task', LATCHED_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, '/scene/markers', 10)
        self.markers_period = self.get_parameter('markers_period_steps').value
        self._build_fixture()
        self.dt_ns = seconds_to_ns(self.get_parameter('dt_s').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.clock_pub = lockstep_publisher(self, Clock, '/clock')
        # With an intra-process bus (bringup --single-process) the lockstep topics between
        # this process's nodes skip the middleware (adept_common.ros.intra_process).
        self.joint_pub = lockstep_publisher(self, JointState, '/joint_states', intra_process)
        self.raw_pub = lockstep_publisher(self, WrenchStamped, '/ft_sensor/raw', intra_process)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Whether the gripper holds the part (latched; on every change): the supervisor ends
        # an assembly whose part someone else released.
        self.gripper_pub = self.create_publisher(Bool, '/adept_sim/gripper_closed', LATCHED_QOS)
        self._publish_gripper()
        # The break-away device's state (latched; on every change): JSON {"tripped": bool,
        # and when tripped "cause", "tangential_force_n", "bending_moment_nm", "time_s"}.
        self.breakaway_pub = self.create_publisher(String, '/adept_sim/breakaway', LATCHED_QOS)
        self._breakaway_reported = None
        self._publish_breakaway()
        lockstep_subscription(self, JointState, '/joint_commands', self._on_command,
                              intra_process)
        self.create_service(Trigger, '/adept_sim/reset', self._on_reset)
        self.create_service(SetBool, '/adept_sim/gripper', self._on_gripper)
        self.create_service(SetBool, '/adept_sim/rcc_lock', self._on_rcc_lock)
        # An operator's hand on the tool (robot identification, thesis 3.1): true grabs the
        # TCP where it is, false lets go; /adept_sim/hand_target moves it (joint positions
        # in position, joint speeds in velocity) along that joint-space path.
        self.create_service(SetBool, '/adept_sim/hand', self._on_hand)
        self.create_subscription(JointState, '/adept_sim/hand_target', self._on_hand_target,
                                 10)
        # The amplifiers (thesis 3.1's "motor power turned off"): false cuts every motor's
        # output (joints free, not braked), true restores it; a reset powers them again.
        self.create_service(SetBool, '/adept_sim/motor_power', self._on_motor_power)
        self.create_timer(self.get_parameter('diagnostics_period_s').value,
                          self._publish_diagnostics)
        self.waiting_since = time.monotonic()
        self.rate_mark = (time.monotonic(), 0)
        self.steps_per_s = 0.0
        # Lockstep traffic travels as CDR bytes in fixed layouts (adept_common.ros.fast_cdr).
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.raw_layout = wrench_stamped_layout(SENSOR_FRAME)
        self.clock_layout = clock_layout()
        self.command_layout = joint_state_layout(JOINT_NAMES, position=0, velocity=0, effort=4)
        self._publish_state()

    @property
    def clock_mode(self) -> str:
        """The gate's clock mode (lockstep or realtime)."""
        return self.gate.clock_mode

    def _new_world(self, part) -> None:
        """(Re)create the world with this part in the gripper (a part change reloads it)."""
        if self.world is not None:
            self.world.close()
        self.world = AdeptWorld(self.urdf, self.plant, part=part,
                                dt_s=self.get_parameter('dt_s').value,
                                substeps=self.get_parameter('substeps').value,
                                solver_iterations=self.get_parameter('solver_iterations').value,
                                gui=self.get_parameter('gui').value)
        self.world.set_breakaway_limits(
            self.get_parameter('breakaway_tangential_force_n').value,
            self.get_parameter('breakaway_bending_moment_nm').value)
        self.world.reset(self.initial_q)
        self.hand = Hand(self.world, self.model)
        self._add_plate()
        if hasattr(self, 'gripper_pub'):
            self._publish_gripper()

    def _add_plate(self) -> None:
        try:
            plate = list(self.get_parameter('plate').value)
        except ParameterUninitializedException:
            return
        if len(plate) != 6 or not all(math.isfinite(v) for v in plate) \
                or min(plate[3:]) <= 0.0:
            raise ValueError('plate needs [x, y, top z, half x, half y, half thickness] with '
                             'positive half sizes')
        x, y, top, hx, hy, hz = plate
        self.world.add_box((hx, hy, hz), (x, y, top - hz))

    def _task_from(self, overrides: dict):
        """Return the task the parameters (with overrides) describe, or None."""
        name = overrides.get('task', self.get_parameter('task').value)
        if name not in ('',) + self.tasks:
            raise FixtureError(f"task must be '' or one of {', '.join(self.tasks)}; got "
                               f"'{name}'")
        if not name:
            return None
        spec = self.fixture_specs[name]
        values = param_set_values(self, f'{name}.', spec.params, overrides)
        seed = int(overrides.get('seed', self.get_parameter('seed').value))
        try:
            return spec.task(seed, **values)
        except ParamError as error:
            raise FixtureError(f'{name}: {error}') from None

    def _build_fixture(self) -> None:
        """Build the task's fixture anew and publish its description on /scene/task."""
        part = self.fixture_specs[self.task.name].part if self.task is not None else PEG
        if self.world is None or self.world.part != part:
            self.fixture = None
            self._new_world(part)
        if self.fixture is not None:
            self.fixture.remove(self.world.client)
            self.fixture = None
        if self.task is not None:
            self.fixture = self.fixture_specs[self.task.name].build(self.world, self.task)
            self.get_logger().info(f'fixture {self.task.name}: seed {self.task.seed}, '
                                   f'{self.task.describe()}')
        self.task_pub.publish(String(data=self.task.to_json() if self.task is not None
                                     else json.dumps({'name': ''})))

    # --- parameters --------------------------------------------------------------------
    def _on_set_parameters(self, params) -> object:
        overrides = {p.name: p.value for p in params}
        if any(name in ('task', 'seed') or name.split('.')[0] in self.tasks
               for name in overrides):
            try:
                self._task_from(overrides)
            except FixtureError as error:
                return refuse(str(error))
        if 'clock_mode' in overrides and overrides['clock_mode'] not in CLOCK_MODES:
            return refuse(f"clock_mode must be one of {', '.join(CLOCK_MODES)}; "
                          f"got '{overrides['clock_mode']}'")
        for name, value in overrides.items():
            if name == 'clock_mode':
                self.gate.clock_mode = value
            elif name == 'lockstep_timeout_s':
                self.timeout_s = value
            elif name == 'command_hold_steps':
                self.gate.hold_steps = value
            elif name == 'clock_period_steps':
                self.clock_period = value
            elif name == 'markers_period_steps':
                self.markers_period = value
        if {'breakaway_tangential_force_n', 'breakaway_bending_moment_nm'} & set(overrides):
            self.world.set_breakaway_limits(*(overrides.get(name, self.get_parameter(name).value)
                                              for name in ('breakaway_tangential_force_n',
                                                           'breakaway_bending_moment_nm')))
        return accept()

    # --- commands ----------------------------------------------------------------------
    def _reject(self, reason: str) -> None:
        count = self.gate.reject()
        self.get_logger().warning(f'rejected command: {reason} ({count} so far)',
                                  throttle_duration_sec=1.0)

    def _validate(self, data: bytes):
        """(stamp, command) of a command in any layout, or None (rejected with the reason)."""
        try:
            msg = deserialize_message(data, JointState)
        except Exception:                          # noqa: B902 - malformed bytes
            self._reject('not a JointState')
            return None
        command = arm_values(msg.name, msg.effort)
        if command is not None:
            return stamp_to_ns(msg.header.stamp), command
        if len(msg.effort) != len(JOINT_NAMES):
            self._reject(f'{len(msg.effort)} efforts, need {len(JOINT_NAMES)}')
        elif joint_order(tuple(msg.name)) is None:
            self._reject(f'joint names {list(msg.name)}, need {list(JOINT_NAMES)}')
        else:
            self._reject('non-finite effort')
        return None

    def _on_command(self, data: bytes) -> None:
        fast = self.command_layout.decode(data)
        if fast is not None and finite_array(fast[1]['effort']):
            stamp, command = fast[0], fast[1]['effort'].copy()
        else:                           # another layout, or bad: the full check with reasons
            checked = self._validate(data)
            if checked is None:
                return
            stamp, command = checked
        now = self.world.step_count * self.dt_ns
        verdict = self.gate.offer(stamp, now, command)
        if verdict == 'ahead':
            self.get_logger().warning(f'rejected command: stamped {stamp} ns, ahead of sim '
                                      f'time {now} ns', throttle_duration_sec=1.0)
        elif verdict == 'fresh' and self.clock_mode == LOCKSTEP:
            self._advance()

    def _advance(self) -> None:
        """Step the world with the gate's command (or braked), publish step k+1."""
        command, change = self.gate.take()
        if change == 'release':
            self.world.set_brake(False)
            self.get_logger().info('commands are back: safe stop released')
        elif change == 'stop':
            self.world.set_brake(True)
            self.get_logger().error(f'no command for {self.gate.held_steps} steps: safe stop '
                                    '(zero effort, joints braked)')
        self.world.step(command)
        if self.world.breakaway_tripped is not self._breakaway_reported:
            self._publish_breakaway()
        self._publish_state()

    def _publish_breakaway(self) -> None:
        world = getattr(self, 'world', None)
        if world is None or not hasattr(self, 'breakaway_pub'):
            return
        tripped = world.breakaway_tripped
        self._breakaway_reported = tripped
        if tripped is not None:
            self.get_logger().error(f"break-away device tripped at {tripped['time_s']} s: "
                                    f"{tripped['cause']}; the end-effector dangles on its "
                                    'tether (/adept_sim/reset re-attaches it)')
        self.breakaway_pub.publish(String(data=json.dumps(
            {'tripped': tripped is not None, **(tripped or {})})))

    def _publish_state(self, again: bool = False) -> None:
        """Publish step k (again: the same step re-offered, its markers not repeated)."""
        stamp = self.world.step_count * self.dt_ns
        state = self.world.arm_state()
        if self.world.step_count % self.clock_period == 0:
            self.clock_pub.publish(self.clock_layout.encode(stamp))
        if self.markers_period and not again and self.world.step_count % self.markers_period == 0 \
                and self.markers_pub.get_subscription_count():     # only when watched
            self._publish_markers(stamp)
        self.joint_pub.publish(self.joint_layout.encode(
            stamp, position=state.position, velocity=state.velocity,
            effort=self.world.last_output))
        self.raw_pub.publish(self.raw_layout.encode(stamp, wrench=self.world.raw_sensor()))
        self.waiting_since = time.monotonic()

    def _publish_markers(self, stamp_ns: int) -> None:
        """Robot links and fixture parts as simple shapes, frame base_link (RViz, Foxglove)."""
        array = MarkerArray()
        sec, nanosec = split_ns(stamp_ns)
        shapes = robot_shapes(self.world)
        if self.fixture is not None:
            shapes += self.fixture.shapes(self.world.client)
        for shape in shapes:
            marker = Marker()
            marker.header.frame_id = BASE_FRAME
            marker.header.stamp.sec, marker.header.stamp.nanosec = sec, nanosec
            marker.ns, marker.id = shape.ns, shape.id
            marker.type = Marker.CUBE if shape.kind == 'cube' else Marker.CYLINDER
            marker.action = Marker.ADD
            p, q = marker.pose.position, marker.pose.orientation
            p.x, p.y, p.z = (float(v) for v in shape.position)
            q.x, q.y, q.z, q.w = (float(v) for v in shape.orientation)
            marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in shape.scale)
            c = marker.color
            c.r, c.g, c.b, c.a = (float(v) for v in shape.rgba)
            marker.frame_locked = False
            array.markers.append(marker)
        self.markers_pub.publish(array)

    # --- execution ---------------------------------------------------------------------
    def spin(self, executor, keep_running) -> None:
        """Run the node's clock: lockstep waits with timeouts, realtime a deadline loop."""
        try:
            self._spin_loop(executor, keep_running)
        except RCLError:
            if keep_running():
                raise           # a real failure; at shutdown the context is gone

    def _spin_loop(self, executor, keep_running) -> None:
        deadline = time.monotonic() + self.world.dt_s
        while keep_running():
            if self.clock_mode == LOCKSTEP:
                remaining = self.waiting_since + self.timeout_s - time.monotonic()
                if remaining > 0.0:
                    executor.spin_once(timeout_sec=min(remaining, 0.1))
                    continue
                if self.gate.controller_seen:
                    self.gate.miss()
                    self.get_logger().warning(f'lockstep: no command for step '
                                              f'{self.world.step_count} within '
                                              f'{self.timeout_s} s ({self.gate.misses} '
                                              'misses)', throttle_duration_sec=1.0)
                    self._advance()
                else:
                    self._publish_state(again=True)   # nobody answers yet: offer step k again
                deadline = time.monotonic() + self.world.dt_s
            else:
                remaining = deadline - time.monotonic()
                if remaining > 0.0:
                    executor.spin_once(timeout_sec=remaining)
                    continue
                self.gate.realtime_tick()
                self._advance()
                deadline += self.world.dt_s
                if time.monotonic() - deadline > 0.1:   # far behind: do not try to catch up
                    deadline = time.monotonic() + self.world.dt_s

    # --- services ----------------------------------------------------------------------
    def _on_reset(self, request, response):
        try:
            self.task = self._task_from({})
        except FixtureError as error:             # validated on set: should not happen
            response.success = False
            response.message = str(error)
            return response
        self.world.reset(self.initial_q)
        self._build_fixture()
        self.gate.reset()
        self._publish_gripper()
        self._publish_breakaway()
        response.success = True
        response.message = 'world reset to the initial joint positions, sim time 0' + (
            f', fixture {self.task.name} seed {self.task.seed} rebuilt' if self.task else '')
        self._publish_state()
        return response

    def _publish_gripper(self) -> None:
        world = getattr(self, 'world', None)
        if world is not None:
            self.gripper_pub.publish(Bool(data=bool(world.grasped)))

    def _on_gripper(self, request, response):
        try:
            if request.data:
                self.world.grasp_part()
                response.message = 'part grasped'
            else:
                self.world.release_part()
                response.message = 'part released'
            response.success = True
            self._publish_gripper()
        except WorldError as error:
            response.success = False
            response.message = str(error)
        return response

    def _on_hand(self, request, response):
        if request.data:
            self.hand.grab()
            response.message = 'the hand holds the tool'
        else:
            self.hand.release()
            response.message = 'the hand let go'
        response.success = True
        return response

    def _on_motor_power(self, request, response):
        self.world.set_motor_power(request.data)
        response.message = 'motor power on' if request.data else 'motor power off'
        if not request.data:
            self.get_logger().info('motor power off: the joints are free')
        response.success = True
        return response

    def _on_hand_target(self, msg: JointState) -> None:
        position = arm_values(msg.name, msg.position)
        speed = arm_values(msg.name, msg.velocity)
        if position is None or speed is None:
            self.get_logger().warning('rejected hand target: it needs positions and speeds '
                                      'of joint1..joint4')
            return
        try:
            self.hand.set_target(position, speed)
        except HandError as error:
            self.get_logger().warning(f'rejected hand target: {error}')

    def _on_rcc_lock(self, request, response):
        self.world.set_rcc_locked(request.data)
        response.success = True
        response.message = 'RCC locked' if request.data else 'RCC compliant'
        return response

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        mark_time, mark_steps = self.rate_mark
        if now > mark_time:
            self.steps_per_s = (self.world.step_count - mark_steps) / (now - mark_time)
        self.rate_mark = (now, self.world.step_count)
        gate = self.gate
        clocks = self.count_publishers('/clock')
        if clocks > 1:
            self.get_logger().error(
                f'{clocks} publishers of /clock in this ROS domain: another simulator runs '
                'here; nodes on sim time see two clocks (give each graph its own '
                'ROS_DOMAIN_ID)', throttle_duration_sec=10.0)
        if clocks > 1:
            level, message = DiagnosticStatus.ERROR, (f'another simulator in this domain '
                                                      f'({clocks} /clock publishers)')
        elif self.world.breakaway_tripped is not None:
            level, message = DiagnosticStatus.ERROR, (
                f"break-away tripped: {self.world.breakaway_tripped['cause']}")
        elif gate.safe_stop:
            level, message = DiagnosticStatus.ERROR, 'safe stop: no valid commands'
        elif not gate.controller_seen:
            level, message = DiagnosticStatus.WARN, 'waiting for a controller'
        elif gate.misses or gate.rejected:
            level, message = DiagnosticStatus.WARN, 'running; commands missed or rejected'
        else:
            level, message = DiagnosticStatus.OK, 'running'
        publish_diagnostics(self, self.diag_pub, diagnostic_status(self, level=level,
                            message=message, values={
                                'clock_mode': self.clock_mode,
                                'clock_publishers': clocks,
                                'step': self.world.step_count,
                                'sim_time_s': f'{self.world.time_s:.3f}',
                                'steps_per_s': f'{self.steps_per_s:.1f}',
                                'real_time_factor': f'{self.steps_per_s * self.world.dt_s:.3f}',
                                'misses': gate.misses,
                                'late_commands': gate.late,
                                'rejected_commands': gate.rejected,
                                'safe_stop': gate.safe_stop,
                                'rcc_locked': self.world.rcc_locked,
                                'part_grasped': self.world.grasped,
                                'hand_holding': self.hand.holding,
                                'motor_power': self.world.powered,
                                'breakaway_tripped': self.world.breakaway_tripped is not None,
                                'breakaway_trips': self.world.breakaway_trips,
                                'breakaway_peak_tangential_n':
                                    f'{self.world.breakaway_peak[0]:.1f}',
                                'breakaway_peak_bending_nm':
                                    f'{self.world.breakaway_peak[1]:.2f}',
                                'task': self.task.name if self.task else '',
                                'seed': self.task.seed if self.task else ''}))

    def destroy_node(self) -> None:
        """Close the world with the node."""
        if self.world is not None:
            self.world.close()
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of the adept_sim executable."""
    run_node(SimNode, args, spin=lambda node, executor, keep: node.spin(executor, keep),
             name='adept_sim', give_up_after_s=STOP_GIVE_UP_S)


if __name__ == '__main__':
    main()
