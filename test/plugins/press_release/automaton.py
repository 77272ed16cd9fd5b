"""The toy assembly's automaton: descend, press for a while, retract (a test plug-in)."""

from dataclasses import dataclass

import numpy as np

from adept_common.params import param
from assembly_supervisor.automaton import Automaton, on_status, State, Transition
from assembly_supervisor.behaviours import Move, Retract
from assembly_supervisor.spec import AssemblyParams, AssemblySpec


@dataclass(frozen=True)
class PressParams(AssemblyParams):
    """How hard and how long to press."""

    press_force_n: float = param(15.0, 'press force (N)', low=1.0, high=60.0)
    press_time_s: float = param(0.3, 'press duration (s)', low=0.01, high=10.0)
    contact_n: float = param(8.0, 'contact when the sensed force passes this (N)', low=1.0,
                             high=50.0)


class Press(Move):
    """Move's constant press, averaging the sensed force into memory."""

    def tick(self, ctx):
        """Press and note the force."""
        forces = ctx.memory.setdefault('forces', [])
        forces.append(ctx.fz)
        return super().tick(ctx)


def build(task, params: PressParams) -> Automaton:
    """Build the automaton."""
    return Automaton('press_release', [
        State('DESCEND', Move(params.press_force_n), timeout_s=10.0, transitions=[
            Transition('contact', lambda ctx: ctx.fz > params.contact_n, ('PRESS',))]),
        State('PRESS', Press(params.press_force_n), transitions=[
            Transition('pressed', lambda ctx: ctx.t_in_state > params.press_time_s,
                       ('RELEASE',))]),
        State('RELEASE', Retract(height_m=0.02, speed_m_s=0.05),
              transitions=[on_status('arrived', ('DONE',))]),
        State('DONE', outcome='assembled')], 'DESCEND', ('assembled',))


def figures(automaton: Automaton) -> dict:
    """The mean pressing force."""
    forces = automaton.memory.get('forces', [])
    return {'press_force_mean_n': round(float(np.mean(forces)), 2) if forces else None}


ASSEMBLY = AssemblySpec(name='press_release', params=PressParams, build=build,
                        figures=figures)
