"""A trial: one seeded assembly run to its outcome, offline (no ROS) or through a graph.

A trial is a pure function of (task, parameters, seed) -> result JSON. Offline, it runs the
same cores as the node graph: the world and the JR3 chain (closed_loop), the controller cycle
(adept_nac.cycle) and the supervisor's core (assembly_supervisor.runner, with its command
throttle and the node's command lead), so a run here follows the graph's semantics; the
controller's mode and the RCC are configured as the assembly's parameters ask.

Parameters are one flat dict of `<task>.*` names without the prefix: each belongs to the
fixture's variants (adept_sim) or to the assembly (supervisor); split_params sorts them.
"""

from dataclasses import dataclass, field, fields
import time

import numpy as np

from adept_common.params import ParamError
from adept_common.robot import HOME_Q
from adept_common.timebase import ns_to_seconds, seconds_to_ns
from adept_nac.admittance import AdmittanceGains, default_gains, ForceOverride
from adept_nac.control import ControlConfigError
from adept_sim.world import WorldError
from assembly_rigs.closed_loop import ClosedLoop
from assembly_supervisor.runner import SupervisorCore
from assembly_supervisor.spec import load

COMMAND_LEAD_S = 0.005


@dataclass
class Trace:
    """Samples of a run every `every` steps: time, TCP pose, sensed wrench, state."""

    t: list = field(default_factory=list)
    pose: list = field(default_factory=list)
    wrench: list = field(default_factory=list)
    state: list = field(default_factory=list)
    events: list = field(default_factory=list)      # TransitionRecord.as_dict() of each


def override_of(force: np.ndarray) -> ForceOverride:
    """Return the ForceOverride of a command's force vector (NaN: spring on that axis)."""
    selection = np.isfinite(force)
    return ForceOverride(selection, np.where(selection, force, 0.0))


def split_params(task: str, values: dict) -> tuple:
    """(fixture variants, assembly parameters) of flat `<task>.*` values (prefix stripped).

    ParamError on a name neither side has.
    """
    spec, fixture_spec = load(task)
    fixture_names = {f.name for f in fields(fixture_spec.params)}
    assembly_names = {f.name for f in fields(spec.params)}
    unknown = sorted(set(values) - fixture_names - assembly_names)
    if unknown:
        raise ParamError(f"unknown {task} parameter(s): {', '.join(unknown)} (fixture: "
                         f"{', '.join(sorted(fixture_names)) or 'none'}; assembly: "
                         f"{', '.join(sorted(assembly_names))})")
    return ({k: v for k, v in values.items() if k in fixture_names},
            {k: v for k, v in values.items() if k in assembly_names})


def ros_values(task: str, values: dict) -> tuple:
    """split_params with each value typed as the nodes declare it (20 -> 20.0 for a double).

    A parameter file's 20 is an INTEGER, which a node refuses for a DOUBLE parameter (and
    then cannot start); ParamSet.coerce types them as ParamSet.create does (tuples as lists).
    """
    spec, fixture_spec = load(task)
    fixture_values, assembly_values = split_params(task, values)

    def typed(cls, named: dict) -> dict:
        return {name: list(v) if isinstance(v, tuple) else v
                for name, v in cls.coerce(**named).items()}
    return typed(fixture_spec.params, fixture_values), typed(spec.params, assembly_values)


def validate(task: str, values: dict) -> tuple:
    """Return validated (fixture params, assembly params) of a trial's values."""
    spec, fixture_spec = load(task)
    fixture_values, assembly_values = split_params(task, values)
    return (fixture_spec.params.create(**fixture_values),
            spec.create_params(**assembly_values))


def run_offline(task: str, seed: int, values: dict = None, *, noise: bool = True,
                lead_s: float = COMMAND_LEAD_S, trace_every: int = 0,
                max_time_s: float = None, observe=None) -> tuple:
    """Run one assembly to its outcome on the closed loop; return (result dict, Trace).

    The same seed gives the same run (task, sensor noise). observe(loop, fixture, core), if
    given, is called once per step after sensing, before the supervisor's step (diagnostics:
    bench/maze_layer_forces.py); it must not change the world.
    """
    spec, fixture_spec = load(task)
    fixture_params, params = validate(task, values or {})
    task_obj = fixture_spec.make_task(seed, fixture_params)
    fixture = {}

    def scene(world):
        fixture['fixture'] = fixture_spec.build(world, task_obj)

    loop = ClosedLoop(mode='nac', gains=default_gains(), q0=HOME_Q, seed=seed, noise=noise,
                      scene=scene, part=fixture_spec.part)
    core = SupervisorCore(lead_ns=seconds_to_ns(lead_s))
    core.task = task_obj
    core.sensor_tared = True
    trace = Trace() if trace_every else None
    wall0 = time.perf_counter()
    try:
        step = 0
        _apply(core.request_start(spec.run(task_obj, params), params, 0.0,
                                  settings=spec.controller_settings(params)), loop, core)
        while True:
            core.controller_mode = loop.cycle.mode
            q, qd, f_env = loop.sense()
            if observe is not None:
                observe(loop, fixture['fixture'], core)
            stamp = loop.now_ns
            pose = loop.model.forward_kinematics(q)
            # The rig's wall clock is sim time: no stall, no start-up race.
            actions = core.step(stamp, pose, np.array(f_env, float), ns_to_seconds(stamp),
                                tilt=loop.model.tool_tilt(loop.wrench))
            _apply(actions, loop, core)
            if trace is not None:
                trace.events.extend(r.as_dict() for r in actions.records)
                if step % trace_every == 0:
                    trace.t.append(ns_to_seconds(stamp))
                    trace.pose.append(pose.copy())
                    trace.wrench.append(np.array(f_env, float))
                    trace.state.append(core.state_name)
            if core.run is not None and core.run.finished:
                break
            if max_time_s is not None and loop.world.time_s > max_time_s:
                core.fail(f'offline run stopped at {max_time_s:g} s')
                break
            loop.world.step(loop.cycle.step(stamp, q, qd, f_env).command)
            if loop.world.breakaway_tripped is not None and not core.breakaway:
                _apply(core.breakaway_changed(loop.world.breakaway_tripped['cause']), loop,
                       core)
            step += 1
        result = core.run.result()
        result['wall_time_s'] = round(time.perf_counter() - wall0, 2)
        result['steps'] = step
        return result, trace
    finally:
        loop.close()


def gains_from_settings(settings: dict) -> AdmittanceGains:
    """Return the AdmittanceGains nac_controller builds from these parameter values."""
    return default_gains(**settings)


def _apply(actions, loop: ClosedLoop, core: SupervisorCore) -> None:
    """Do what the supervisor core asked, as the node graph would (without messaging)."""
    if actions.configure is not None:
        configure = actions.configure
        try:
            if configure['settings']:          # refused as nac_controller refuses them
                loop.cycle.request_admittance(gains_from_settings(configure['settings']))
        except ControlConfigError as error:
            core.configured('controller', False, str(error))
        else:
            loop.cycle.request_mode(configure['mode'])
            core.configured('controller', True)
        loop.world.set_rcc_locked(configure['rcc_locked'])
        core.configured('rcc', True)
    if actions.command is not None:
        at_ns, command = actions.command
        loop.cycle.push_attractor(at_ns, command.pose)
        loop.cycle.push_velocity(at_ns, command.velocity)
        loop.cycle.push_force(at_ns, override_of(command.force))
    if actions.enable is not None:
        loop.cycle.request_enable(actions.enable)
    if actions.gripper is not None:
        try:
            if actions.gripper:
                loop.world.grasp_part()
            else:
                loop.world.release_part()
        except WorldError:                # refused, as adept_sim's service would refuse it
            pass
