"""The pure cores under the nodes, directly: command gate, controller cycle, supervisor core,
command throttle, playback schedule, recording policy, sim clock."""

import numpy as np
import pytest

from adept_common.resources import share_file
from adept_common.robot import HOME_Q, RobotModel
from adept_nac.admittance import default_gains
from adept_nac.control import default_pd_gains, IdentifiedParams
from adept_nac.cycle import ControllerCycle, MAX_ATTRACTOR_VELOCITY
from adept_sim.gate import CommandGate
from assembly_records.policy import (assembly_file_name, PolicyError, SimClock, split_path,
                                     SplitPolicy, TopicSelection, unique_base)
from assembly_records.schedule import PlaybackSchedule
from assembly_supervisor.assembly import AssemblyRun, ForceLimits
from assembly_supervisor.automaton import Automaton, Behaviour, Command, State, Transition
from assembly_supervisor.runner import (CommandThrottle, CONFIGURE_TIMEOUT_S,
                                        CONTROLLER_GONE_S, STALL_S, STALL_WINDOW_S,
                                        SupervisorCore)
from assembly_supervisor.spec import AssemblyParams

pytestmark = pytest.mark.unit

MS = 1_000_000


# --- the simulator's command gate ---------------------------------------------------------
def test_gate_applies_fresh_commands_holds_then_stops_safely():
    gate = CommandGate(hold_steps=2)
    assert gate.offer(0, 0, [1.0, 2.0, 3.0, 4.0]) == 'fresh'
    command, change = gate.take()
    assert list(command) == [1.0, 2.0, 3.0, 4.0] and change is None
    for _ in range(2):                              # held for hold_steps steps
        gate.miss()
        command, change = gate.take()
        assert list(command) == [1.0, 2.0, 3.0, 4.0] and change is None
    gate.miss()
    command, change = gate.take()
    assert change == 'stop' and gate.safe_stop and not command.any()
    assert gate.misses == 3
    assert gate.offer(4 * MS, 4 * MS, [0.5] * 4) == 'fresh'
    command, change = gate.take()
    assert change == 'release' and not gate.safe_stop and list(command) == [0.5] * 4


def test_gate_counts_late_and_refuses_commands_ahead_of_time():
    gate = CommandGate(hold_steps=5)
    assert gate.offer(0, 3 * MS, [0.0] * 4) == 'late' and gate.late == 1
    assert gate.offer(5 * MS, 3 * MS, [0.0] * 4) == 'ahead' and gate.rejected == 1
    assert not gate.fresh
    realtime = CommandGate(hold_steps=5, clock_mode='realtime')
    assert realtime.offer(0, 3 * MS, [1.0] * 4) == 'fresh'     # any stamp: zero-order hold
    realtime.take()
    realtime.realtime_tick()
    assert realtime.late == 1
    with pytest.raises(ValueError, match='clock_mode must be one of lockstep, realtime'):
        CommandGate(hold_steps=1, clock_mode='warp')


def test_gate_in_realtime_brakes_when_commands_stop_and_releases_when_they_return():
    gate = CommandGate(hold_steps=3, clock_mode='realtime')
    gate.offer(0, 0, [2.0] * 4)
    assert list(gate.take()[0]) == [2.0] * 4
    changes = []
    for _ in range(4):                   # the deadline loop ticks on, no command arrives
        gate.realtime_tick()
        command, change = gate.take()
        changes.append(change)
    assert changes == [None, None, None, 'stop'] and gate.safe_stop and not command.any()
    assert gate.late == 4
    gate.offer(123 * MS, 0, [1.0] * 4)   # realtime: any stamp is taken
    command, change = gate.take()
    assert change == 'release' and list(command) == [1.0] * 4


# --- the controller cycle -------------------------------------------------------------------
@pytest.fixture(scope='module')
def cycle_parts():
    model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
    return model, IdentifiedParams.load(share_file('config/identified.yaml'))


def make_cycle(cycle_parts, mode='nac'):
    model, ident = cycle_parts
    return ControllerCycle(model, ident, pd_gains=default_pd_gains(),
                           admittance_gains=default_gains(), dt_s=1e-3, mode=mode)


def test_cycle_switches_modes_bumplessly_between_cycles(cycle_parts):
    cycle = make_cycle(cycle_parts)
    q, qd = np.array(HOME_Q), np.zeros(4)
    cycle.step(0, q, qd, np.zeros(4))
    cycle.request_mode('ifc')
    assert cycle.mode == 'nac'                       # applied at the next cycle, not now
    out = cycle.step(MS, q, qd, np.zeros(4))
    assert cycle.mode == 'ifc' and any('mode ifc' in e for e in out.events)
    np.testing.assert_allclose(cycle.admittance.theta, q)       # restarted at the robot
    assert np.allclose(out.f_vir, 0.0, atol=1e-9)    # attractor held at the robot: no jump
    with pytest.raises(ValueError, match="unknown mode 'magic'"):
        cycle.request_mode('magic')


def test_cycle_holds_safely_untared_and_stale_and_restarts_on_a_reset(cycle_parts):
    cycle = make_cycle(cycle_parts)
    q, qd = np.array(HOME_Q), np.zeros(4)
    out = cycle.step(0, q, qd, np.zeros(4), tared=False)
    assert cycle.safe_hold and any('safe hold' in e for e in out.events)
    cycle.push_attractor(0, cycle.model.forward_kinematics(q) + [0.05, 0, 0, 0])
    out = cycle.step(MS, q, qd, np.zeros(4), tared=False)
    assert out.f_vir is None                           # attractor ignored in the hold
    out = cycle.step(2 * MS, q, qd, np.zeros(4))
    assert not cycle.safe_hold and out.f_vir[0] > 0    # released: the spring pulls
    cycle.wrench_arrived(2 * MS)
    assert not cycle.is_stale(10 * MS) and cycle.is_stale(23 * MS)
    out = cycle.step(1 * MS, q, qd, np.zeros(4))       # sim time went back: a reset
    assert any('simulator reset' in e for e in out.events)
    assert not cycle.track.pending and not cycle.pending_targets


def test_cycle_disabled_gives_zero_effort_and_pd_refuses_an_unreachable_target(cycle_parts):
    cycle = make_cycle(cycle_parts)
    q, qd = np.array(HOME_Q), np.zeros(4)
    cycle.request_enable(False)
    out = cycle.step(0, q, qd, np.zeros(4))
    assert not cycle.enabled and not out.command.any()
    pd = make_cycle(cycle_parts, mode='pd')
    assert 'unreachable' in pd.push_attractor(0, [5.0, 0.0, 0.2, 0.0])
    assert 'outside the limits' in pd.push_joint_target(0, [0.0, 0.0, 1.0, 0.0])
    assert pd.push_attractor(0, pd.model.forward_kinematics(q)) is None


def test_cycle_clamps_absurd_attractors_and_forces_and_counts_them(cycle_parts):
    from adept_nac.admittance import ForceOverride
    cycle = make_cycle(cycle_parts)
    q, qd = np.array(HOME_Q), np.zeros(4)
    here = cycle.model.forward_kinematics(q)
    cycle.push_attractor(0, here + [0.02, 0.0, -0.03, 0.1])      # near: untouched
    assert cycle.attractor_clamps == 0
    cycle.push_attractor(MS, [1e9, 0.0, -1e9, 1e9])
    assert cycle.attractor_clamps == 1
    _, pose, _ = cycle.pending_targets[-1]
    reach = cycle.model.l1_m + cycle.model.l2_m
    assert np.all(np.isfinite(pose)) and np.hypot(*pose[:2]) <= reach + 0.2 + 1e-9
    cycle.push_force(2 * MS, ForceOverride(np.array([False, False, True, False]),
                                           np.array([0.0, 0.0, -1e9, 0.0])))
    assert cycle.force_clamps == 1
    out = cycle.step(3 * MS, q, qd, np.zeros(4))
    limit = np.asarray(cycle.admittance.gains.max_wrench)
    assert np.all(np.isfinite(out.command)) and np.all(np.abs(out.f_vir) <= limit + 1e-9)
    assert np.all(np.abs(out.command) <= cycle.ident.command_limit + 1e-9)


def test_cycle_clamps_absurd_velocities_and_sensed_wrenches_and_never_outputs_nan(
        cycle_parts, monkeypatch):
    # Found by fuzzing the graph: an attractor velocity of 1e308 m/s or a foreign wrench of
    # 1e308 N made the NAC model overflow into NaN commands.
    q, qd = np.array(HOME_Q), np.zeros(4)
    for push, f_env, counter in (
            (lambda c: c.push_velocity(MS, [1e308, 0.0, -1e9, 1e9]), np.zeros(4),
             'velocity_clamps'),
            (lambda c: None, np.full(4, 1e308), 'sensed_clamps')):
        cycle = make_cycle(cycle_parts)
        cycle.step(0, q, qd, np.zeros(4))
        push(cycle)
        for k in range(1, 30):
            out = cycle.step(k * MS, q, qd, f_env)
            assert np.all(np.isfinite(out.command)), (counter, k, out.command)
            assert np.all(np.abs(out.command) <= cycle.ident.command_limit + 1e-9)
        assert getattr(cycle, counter) >= 1 and cycle.nonfinite_commands == 0
    velocity = cycle.track.at(29 * MS)[1]
    assert np.all(np.abs(velocity) <= MAX_ATTRACTOR_VELOCITY)
    # The last line of defence: whatever went wrong upstream, a NaN is zeroed and counted.
    cycle = make_cycle(cycle_parts)
    monkeypatch.setattr(cycle.admittance, 'update', lambda *a: (np.full(4, np.nan), None,
                                                                cycle_parts_info()))
    out = cycle.step(0, q, qd, np.zeros(4))
    assert not out.command.any() and cycle.nonfinite_commands == 1
    assert any('non-finite command zeroed' in e for e in out.events)


def cycle_parts_info():
    from types import SimpleNamespace
    return SimpleNamespace(distance_clamped=False, wrench_clamped=False, model_limited=False,
                           f_vir=np.zeros(4))


# --- the supervisor's command throttle and core ---------------------------------------------
def test_throttle_sends_only_what_the_controller_cannot_extrapolate():
    throttle = CommandThrottle(5 * MS)
    moving = Command(pose=np.array([0.4, 0.3, 0.2, 0.0]), velocity=np.array([0.01, 0, 0, 0]))
    assert throttle.decide(0, moving) == 5 * MS
    later = Command(pose=moving.at(0.1), velocity=moving.velocity)
    assert throttle.decide(100 * MS, later) is None and throttle.skipped == 1
    turned = Command(pose=later.pose, velocity=np.array([0.0, 0.01, 0, 0]))
    assert throttle.decide(100 * MS, turned) == 105 * MS
    pressed = Command(pose=turned.pose, velocity=turned.velocity,
                      force=np.array([np.nan, np.nan, -20.0, np.nan]))
    assert throttle.decide(100 * MS, pressed) == 105 * MS     # a force change is sent
    assert throttle.sent_count == 3
    # Forces compare as np.allclose does (relative 1e-5): noise below it is not a change.
    for scale, sent in ((1.0 + 2e-6, False), (1.0 + 5e-5, True)):
        again = Command(pose=pressed.pose, velocity=pressed.velocity,
                        force=pressed.force * scale)
        assert (throttle.decide(100 * MS, again) is not None) == sent, scale
    # A force of 1e308 (nan_to_num's largest, as np.inf) is a value like any other.
    huge = Command(pose=pressed.pose, velocity=pressed.velocity,
                   force=np.array([np.nan, np.nan, np.inf, np.nan]))
    assert throttle.decide(100 * MS, huge) is not None
    assert throttle.decide(100 * MS, huge) is None


class Still(Behaviour):
    def tick(self, ctx):
        return Command(pose=np.array(ctx.sense.pose, float))


def tiny_run(seconds=0.5):
    automaton = Automaton('tiny', [
        State('WAIT', Still(), transitions=[Transition('done', lambda ctx: ctx.t_in_state
                                                       > seconds, ('END',))]),
        State('END', outcome='assembled')], 'WAIT', ('assembled',))
    return AssemblyRun(automaton, task='tiny', seed=0, controller='ifc', rcc='compliant',
                       strategy='')


class Task:
    name, seed = 'tiny', 0


def ready_core():
    core = SupervisorCore(lead_ns=5 * MS)
    core.task = Task()
    core.sensor_tared = True
    core.controller_mode = 'nac'
    core.step(0, np.zeros(4), np.zeros(4), 100.0)
    return core


def test_core_reports_why_it_cannot_start():
    core = SupervisorCore(lead_ns=5 * MS)
    assert 'reports no fixture, not tiny' in core.not_ready('tiny', 0.0)
    core.task = Task()
    assert 'no joint states and wrench' in core.not_ready('tiny', 0.0)
    core.step(0, np.zeros(4), np.zeros(4), 10.0)
    assert 'not tared' in core.not_ready('tiny', 10.5)
    core.sensor_tared = True
    assert 'nothing on /nac/mode' in core.not_ready('tiny', 10.5)
    core.controller_mode = 'nac'
    assert core.not_ready('tiny', 10.5) == ''
    assert 'lately' in core.not_ready('tiny', 12.0)           # data older than 1 s


def test_an_idle_core_keeps_time_without_a_pose_and_ticks_once_started():
    # The node skips the kinematics while no assembly configures or runs.
    core = SupervisorCore(lead_ns=5 * MS)
    core.task, core.sensor_tared, core.controller_mode = Task(), True, 'nac'
    assert not core.ticking
    assert core.step(0, None, None, 100.0).command is None
    assert core.not_ready('tiny', 100.5) == ''           # the idle step counts as fresh data
    core.request_start(tiny_run(), AssemblyParams.create(), 100.5)
    assert core.ticking
    core.configured('rcc', True)
    core.configured('controller', True)
    started = core.step(MS, np.zeros(4), np.zeros(4), 100.6)
    assert core.phase == 'RUNNING' and started.results[0]['outcome'] is None
    ended = []
    for k in range(2, 100000):
        ended = core.step(k * MS, np.zeros(4), np.zeros(4), 100.6).results
        if ended:
            break
    assert ended[-1]['outcome'] == 'assembled' and not core.ticking
    core.step(0, None, None, 101.0)                       # a reset while finished: idle
    assert core.phase == 'IDLE'


def test_core_configures_then_runs_then_reports():
    core = ready_core()
    params = AssemblyParams.create(controller='ifc', rcc='compliant')
    actions = core.request_start(tiny_run(), params, 100.0, settings={'k_vir': [1.0] * 4})
    assert actions.configure == {'mode': 'ifc', 'rcc_locked': False,
                                 'settings': {'k_vir': [1.0] * 4}}
    assert core.state_name == 'CONFIGURING' and 'running' in core.not_ready('tiny', 100.0)
    assert not core.step(MS, np.zeros(4), np.zeros(4), 100.0).results   # not configured
    core.configured('rcc', True)
    assert not core.step(MS, np.zeros(4), np.zeros(4), 100.0).results   # no gains yet
    core.configured('controller', True)
    assert not core.step(2 * MS, np.zeros(4), np.zeros(4), 100.0).results   # mode still nac
    core.controller_mode = 'ifc'
    actions = core.step(3 * MS, np.zeros(4), np.zeros(4), 100.0)
    assert actions.results[0]['outcome'] is None and actions.results[0]['controller'] == 'ifc'
    assert actions.command is not None and actions.command[0] == 8 * MS   # the lead
    t, ended = 3 * MS, []
    while not ended:
        t += MS
        ended = core.step(t, np.zeros(4), np.zeros(4), 100.0).results
    assert ended[-1]['outcome'] == 'assembled' and ended[-1]['rcc'] == 'compliant'
    assert not core.running and core.state_name == 'END'


def test_core_fails_a_start_it_cannot_configure_and_a_run_whose_data_stop():
    core = ready_core()
    core.request_start(tiny_run(), AssemblyParams.create(controller='ifc'), 100.0)
    core.configured('rcc', True)
    core.configured('controller', True)
    ended = core.step(MS, np.zeros(4), np.zeros(4), 100.0 + CONFIGURE_TIMEOUT_S + 1.0)
    assert ended.results[-1]['outcome'] == 'failed'
    assert 'did not switch to ifc' in ended.results[-1]['reason']
    core = ready_core()
    core.request_start(tiny_run(), AssemblyParams.create(), 100.0)
    refused = core.configured('rcc', False, 'no service')
    assert 'could not set the RCC: no service' in refused.results[-1]['reason']
    core = ready_core()
    core.request_start(tiny_run(seconds=100.0), AssemblyParams.create(), 100.0)
    core.configured('rcc', True)
    core.configured('controller', True)
    core.step(MS, np.zeros(4), np.zeros(4), 100.0)
    assert core.watchdog(100.0 + STALL_S / 2).results == []
    stalled = core.watchdog(100.0 + STALL_S + 0.1).results
    assert stalled[-1]['outcome'] == 'failed' and 'no sensed data' in stalled[-1]['reason']


def test_core_names_the_sensed_stream_that_stopped():
    # ft_sensor dead in lockstep: adept_sim still offers its steps (joint states arrive),
    # no wrench does, so no synchronised step reaches the core.
    core = running_core()
    core.arrived('wrench', 100.0)
    for k in range(1, 12):
        core.arrived('joints', 100.0 + 0.5 * k)
    assert core.watchdog(100.0 + STALL_S - 0.1).results == []
    ended = core.watchdog(100.0 + STALL_S + 0.5).results
    assert ended[-1]['outcome'] == 'failed'
    assert ended[-1]['reason'].startswith('no /ft_sensor/wrench (ft_sensor) for 5 s')


def running_core(seconds=100.0):
    core = ready_core()
    core.request_start(tiny_run(seconds=seconds), AssemblyParams.create(), 100.0)
    core.configured('rcc', True)
    core.configured('controller', True)
    core.step(MS, np.zeros(4), np.zeros(4), 100.0)
    assert core.phase == 'RUNNING'
    return core


def test_core_refuses_a_start_the_controller_would_not_hear():
    core = ready_core()
    assert core.not_ready('tiny', 100.0) == ''
    core.controller_unsubscribed = ('/nac/force_command',)
    reason = core.not_ready('tiny', 100.0)
    assert 'nac_controller does not subscribe /nac/force_command' in reason
    core.controller_alive = False                   # the graver reason first
    assert 'not in the ROS graph' in core.not_ready('tiny', 100.0)
    core.controller_alive, core.controller_unsubscribed = True, ()
    assert core.not_ready('tiny', 100.0) == ''


def test_core_refuses_starts_and_fails_runs_without_a_live_controller():
    core = ready_core()
    core.controller_alive = False            # /nac/mode is latched: it outlives the node
    assert 'nac_controller is not in the ROS graph' in core.not_ready('tiny', 100.0)
    core = running_core()
    core.controller_alive = False
    assert core.watchdog(100.5).results == []            # discovery may miss it a moment
    core.step(2 * MS, np.zeros(4), np.zeros(4), 101.0)
    assert core.watchdog(100.5 + CONTROLLER_GONE_S / 2).results == []
    ended = core.watchdog(100.5 + CONTROLLER_GONE_S).results
    assert ended[-1]['outcome'] == 'failed' and 'nac_controller stopped' in ended[-1]['reason']
    core = running_core()
    core.controller_alive = False
    core.watchdog(100.5)
    core.controller_alive = True                          # back in time: no failure
    core.watchdog(101.0)
    core.controller_alive = False
    assert core.watchdog(101.5).results == [] and core.running


def test_core_fails_a_run_whose_sim_time_crawls_on_wall_time():
    # A dead node in lockstep: adept_sim steps once per lockstep timeout, data keep coming.
    core = running_core()
    core.watchdog(100.0)
    t_ns, wall = MS, 100.0
    ended = []
    while not ended and wall < 100.0 + 3 * STALL_WINDOW_S:
        wall += 0.25
        t_ns += MS                                        # 1 ms of sim time per 0.25 s
        ended = core.step(t_ns, np.zeros(4), np.zeros(4), wall).results \
            + core.watchdog(wall).results
    assert ended and ended[-1]['outcome'] == 'failed', ended
    assert 'the graph stalled' in ended[-1]['reason']
    assert wall <= 100.0 + 2 * STALL_WINDOW_S + 0.5
    core = running_core(seconds=1e6)                       # a healthy slow graph: no failure
    t_ns, wall = MS, 100.0
    for _ in range(200):
        wall += 0.25
        t_ns += 50 * MS                                   # 0.2 x real time
        assert not core.step(t_ns, np.zeros(4), np.zeros(4), wall).results
        assert not core.watchdog(wall).results


def test_core_ends_the_run_on_a_simulator_reset_and_on_abort():
    core = ready_core()
    core.request_start(tiny_run(seconds=100.0), AssemblyParams.create(), 100.0)
    core.configured('rcc', True)
    core.configured('controller', True)
    core.step(10 * MS, np.zeros(4), np.zeros(4), 100.0)
    actions = core.step(5 * MS, np.zeros(4), np.zeros(4), 100.0)     # time went back
    assert actions.results[-1]['outcome'] == 'failed' and actions.state == 'IDLE'
    assert actions.enable is True and 'adept_sim reset' in actions.results[-1]['reason']
    core.request_start(tiny_run(seconds=100.0), AssemblyParams.create(), 100.0)
    core.configured('rcc', True)
    core.configured('controller', True)
    core.step(6 * MS, np.zeros(4), np.zeros(4), 100.0)
    aborted = core.abort('by the user').results[-1]
    assert aborted['outcome'] == 'aborted' and aborted['reason'] == 'by the user'
    assert core.abort('again').results == []
    # A reset seen while configuring came before the run began (a start accepted before the
    # reset's steps arrived): configured again, the run goes on from the new world.
    core = ready_core()
    core.step(10 * MS, np.zeros(4), np.zeros(4), 100.0)
    core.request_start(tiny_run(), AssemblyParams.create(rcc='compliant'), 100.0,
                       settings={'k_vir': [1.0] * 4})
    core.configured('rcc', True)
    again = core.step(0, np.zeros(4), np.zeros(4), 100.0)             # time went back
    assert not again.results and again.configure == {
        'mode': 'nac', 'rcc_locked': False, 'settings': {'k_vir': [1.0] * 4}}
    assert core.state_name == 'CONFIGURING'
    core.configured('rcc', True)
    core.configured('controller', True)
    t, outcomes = 0, []
    while None in outcomes or not outcomes:
        t += MS
        outcomes = [r['outcome'] for r in core.step(t, np.zeros(4), np.zeros(4), 100.0).results]
    assert outcomes[-1] == 'assembled'
    # A second simulator in the domain: time jumps back too, and the reason says why.
    core = running_core()
    core.clock_publishers = 2
    jumped = core.step(0, np.zeros(4), np.zeros(4), 101.0).results[-1]
    assert '2 /clock publishers in this ROS domain: another simulator' in jumped['reason']


# --- the player's schedule and the recorder's policy ----------------------------------------
def test_playback_schedule_scales_holds_and_rebases():
    schedule = PlaybackSchedule(rate=2.0, bag0_ns=10 * 10**9, wall0=100.0,
                                clock_period_ns=10 * MS)
    assert schedule.due(11 * 10**9) == pytest.approx(100.5)        # 1 s of bag at rate 2
    schedule.hold(3.0)
    assert schedule.due(11 * 10**9) == pytest.approx(103.5)
    schedule.rebase(12 * 10**9, 200.0)
    assert schedule.due(12 * 10**9) == pytest.approx(200.0)
    ticks = schedule.clocks_until(10 * 10**9 + 25 * MS)
    assert ticks == [10 * 10**9, 10 * 10**9 + 10 * MS, 10 * 10**9 + 20 * MS]
    assert schedule.clocks_until(10 * 10**9 + 35 * MS, wall_now=0.0) == []   # none due yet
    with pytest.raises(ValueError):
        PlaybackSchedule(rate=0.0, bag0_ns=0, wall0=0.0)


def test_topic_selection_split_and_names(tmp_path):
    selection = TopicSelection.create(regex='/fast.*', exclude=['/fast_x'])
    assert selection.selected('/fast_a') and not selection.selected('/fast_x')
    assert not selection.selected('/slow')
    assert TopicSelection.create().selected('/anything')
    assert TopicSelection.create(topics=['/a'], exclude_regex='^/a$').selected('/a') is False
    with pytest.raises(PolicyError, match='regex: bad regex'):
        TopicSelection.create(regex='([')
    split = SplitPolicy(size_mb=0.001, duration_s=2.0)
    assert split.due(2000, 0, 0) and not split.due(10, 0, 10**9)
    assert split.due(10, 0, 3 * 10**9)
    with pytest.raises(PolicyError, match='split_size_mb must be >= 0'):
        SplitPolicy(size_mb=-1.0)
    base = unique_base(str(tmp_path), 'run', now=1_000_000.25)
    (tmp_path / f'{base}.mcap').write_bytes(b'')
    assert unique_base(str(tmp_path), 'run', now=1_000_000.25) == f'{base}-2'
    assert split_path('out', base, 0).endswith(f'{base}.mcap')
    assert split_path('out', base, 2).endswith(f'{base}_2.mcap')
    assert assembly_file_name({'task': 'sun_gear', 'seed': 7}) == 'sun_gear_seed7'


def test_sim_clock_interpolates_between_ticks_and_never_goes_back():
    wall = [0]
    clock = SimClock(wall_clock=lambda: wall[0])
    assert clock.now() == 0
    clock.tick(1_000 * MS)
    wall[0] = 10 * MS                          # 10 ms of wall time later
    clock.tick(1_010 * MS)                      # 10 ms of sim: rate stays 1
    wall[0] = 15 * MS
    assert clock.now() == 1_015 * MS
    wall[0] = 40 * MS                           # past the next expected tick: capped
    assert clock.now() == 1_020 * MS
    clock.tick(5 * MS)                          # a simulator reset
    assert clock.now() >= 5 * MS


def test_core_ends_the_run_when_someone_else_releases_the_part():
    core = running_core()
    assert core.gripper_changed(True).results == []
    ended = core.gripper_changed(False).results
    assert ended[-1]['outcome'] == 'failed'
    assert 'released by a /adept_sim/gripper call from outside' in ended[-1]['reason']
    assert not core.running
    assert core.gripper_changed(False).results == []      # idle: nothing to end
    # The assembly's own release (its command) is no failure.
    core = running_core()
    core.gripper = False
    assert core.gripper_changed(False).results == [] and core.running


def limited_run():
    automaton = Automaton('tiny', [
        State('WAIT', Still(), transitions=[Transition('done', lambda ctx: ctx.t_in_state
                                                       > 100.0, ('END',))]),
        State('END', outcome='assembled')], 'WAIT', ('assembled', 'failed'))
    return AssemblyRun(automaton, task='tiny', seed=0, controller='nac', strategy='',
                       limits=ForceLimits(300.0, 10.0, 0.05))


@pytest.mark.parametrize('wrench, what', [((0.0, 0.0, 400.0, 0.0), 'force 400 N above 300 N'),
                                          ((0.0, 0.0, 20.0, 12.0),
                                           'z moment 12.00 N m above 10 N m')])
def test_a_run_ends_when_a_force_limit_holds_longer_than_its_allowance(wrench, what):
    from assembly_supervisor.automaton import Sense
    pose = np.array([0.4, 0.3, 0.2, 0.0])
    run = limited_run()
    run.start(Sense(0.0, pose, np.zeros(4)))
    t = 0.0
    for _ in range(30):                       # a 30 ms impact peak: allowed
        t += 1e-3
        run.tick(Sense(t, pose, np.array(wrench)))
    t += 1e-3
    run.tick(Sense(t, pose, np.zeros(4)))
    assert not run.finished
    for _ in range(60):                       # held 60 ms: the limit trips at 50 ms
        t += 1e-3
        command, _ = run.tick(Sense(t, pose, np.array(wrench)))
    result = run.result()
    assert result['outcome'] == 'failed' and what in result['reason']
    assert 'for 50 ms (in WAIT); the robot backed off 5 mm' in result['reason']
    assert command.pose[2] == pytest.approx(pose[2] + 0.005) and command.enabled


def test_every_assembly_has_the_force_limits_as_parameters():
    from adept_common import registry
    from assembly_supervisor.spec import load
    for name in registry.names():
        spec, _ = load(name)
        params = spec.create_params()
        assert (params.max_force_n, params.max_torque_nm, params.limit_allowance_s) \
            == (300.0, 10.0, 0.05)
        run = spec.run(registry.fixture(name).make_task(0, registry.fixture(name).params()),
                       params)
        assert run.limits == ForceLimits(300.0, 10.0, 0.05)


def test_core_ends_a_run_when_the_breakaway_trips_and_refuses_starts_until_the_reset():
    core = running_core()
    ended = core.breakaway_changed('tangential force 260.1 N above 250 N').results
    assert ended[-1]['outcome'] == 'failed'
    assert ended[-1]['reason'].startswith('the break-away device tripped (tangential force '
                                          '260.1 N above 250 N)')
    assert 'break-away device has tripped' in core.not_ready('tiny', 101.0)
    core.breakaway_changed('')                       # /adept_sim/reset re-attached it
    core.step(3 * MS, np.zeros(4), np.zeros(4), 101.0)
    assert core.not_ready('tiny', 101.0) == ''
