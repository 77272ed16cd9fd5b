"""Run a peg-in-hole assembly without ROS: the same automaton, controller core and world.

The closed loop of adept_sim.harness (world, JR3 chain, NAC core) at 1 kHz, driven by the
supervisor's automaton through an AttractorTrack with the node's command lead, so a run here
follows the graph's semantics. For benchmarks (bench/peg_in_hole.py) and tests.
"""

from dataclasses import dataclass, field
import math
import time

import numpy as np

from adept_nac.admittance import default_gains, ForceOverride
from adept_nac.attractor import AttractorTrack
from adept_sim.fixtures import build_peg_in_hole
from adept_sim.harness import ClosedLoop
from adept_sim.tasks import PegInHoleTask
from assembly_supervisor.automaton import Sense
from assembly_supervisor.peg_in_hole import peg_run, PegParams

HOME = (0.0, math.pi / 2, -0.1, 0.0)
COMMAND_LEAD_S = 0.005
NS = 1_000_000_000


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


def run_offline(task: PegInHoleTask, params: PegParams, *, noise: bool = True,
                lead_s: float = COMMAND_LEAD_S, trace_every: int = 0,
                max_time_s: float = None) -> tuple:
    """Run one assembly to its outcome; return (result dict, Trace or None).

    The sensor noise is seeded by the task's seed: the same task gives the same run.
    """
    fixture = {}

    def scene(world):
        fixture['fixture'] = build_peg_in_hole(world, task)

    loop = ClosedLoop(mode='nac', gains=default_gains(), q0=HOME, seed=task.seed,
                      noise=noise, scene=scene)
    run = peg_run(task, params)
    track = AttractorTrack()
    trace = Trace() if trace_every else None
    wall0 = time.perf_counter()
    try:
        t0 = loop.world.time_s
        step = 0
        enabled = True
        while True:
            t = loop.world.time_s - t0
            q = loop.world.arm_state().position
            sense = Sense(t=t, pose=loop.model.forward_kinematics(q),
                          wrench=np.array(loop.f_env, float))
            if step == 0:
                run.start(sense)
                track.hold(sense.pose, 0)
            command, records = run.tick(sense)
            if trace is not None:
                trace.events.extend(r.as_dict() for r in records)
            stamp = int(round((t + lead_s) * NS))
            track.push(stamp, 'pose', command.pose)
            track.push(stamp, 'velocity', command.velocity)
            track.push(stamp, 'force', override_of(command.force))
            if trace is not None and step % trace_every == 0:
                trace.t.append(t)
                trace.pose.append(sense.pose.copy())
                trace.wrench.append(sense.wrench.copy())
                trace.state.append(run.state)
            if run.finished:
                break
            if max_time_s is not None and t > max_time_s:
                run.fail(f'offline run stopped at {max_time_s:g} s')
                break
            enabled = command.enabled
            pose, velocity, override = track.at(int(round(t * NS)))
            loop.step(pose, velocity, override, enabled=enabled)
            step += 1
        result = run.result()
        result['wall_time_s'] = round(time.perf_counter() - wall0, 2)
        result['steps'] = step
        return result, trace
    finally:
        loop.close()
