"""The ram: touch the floor, then slide into the wall at speed (a test plug-in).

It never succeeds on its own: the break-away device or the force limit must end it.
"""

from dataclasses import dataclass

from adept_common.params import param
from assembly_supervisor.automaton import Automaton, on_status, State, Transition
from assembly_supervisor.behaviours import GoTo, Hold, Move
from assembly_supervisor.spec import AssemblyParams, AssemblySpec, settings_with


@dataclass(frozen=True)
class RamParams(AssemblyParams):
    """How fast to ram."""

    speed_m_s: float = param(0.2, 'slide speed toward the wall (m/s)', low=0.01, high=0.5)
    travel_m: float = param(0.15, 'how far the attractor goes (m; the wall is 20 mm away)',
                            low=0.01, high=0.3)


def build(task, params: RamParams) -> Automaton:
    """Build the automaton."""
    def target(ctx):
        return (ctx.sense.pose[0] + params.travel_m, ctx.sense.pose[1])
    return Automaton('wall_ram', [
        State('DESCEND', Move(10.0), timeout_s=10.0, transitions=[
            Transition('contact', lambda ctx: ctx.fz > 6.0, ('RAM',))]),
        State('RAM', GoTo(target, speed_m_s=params.speed_m_s, force_n=10.0,
                          established_n=5.0, low_n=0.0), timeout_s=10.0,
              transitions=[on_status('arrived', ('PUSH',))]),
        State('PUSH', Hold(), transitions=[         # the attractor stays past the wall
            Transition('pushed', lambda ctx: ctx.t_in_state > 2.0, ('PASSED',))]),
        State('PASSED', outcome='assembled')], 'DESCEND', ('assembled',))


def controller_settings(params: RamParams) -> dict:
    """Stiff x-y springs: the wall, not the spring's reach, stops the part."""
    return settings_with(k_vir=[20000.0, 20000.0, 600.0, 4.0],
                         b_vir=[450.0, 450.0, 160.0, 0.3],
                         max_distance=[0.05, 0.05, 0.05, 4.5],
                         max_wrench=[400.0, 400.0, 150.0, 4.0])


def figures(automaton: Automaton) -> dict:
    """None of its own."""
    return {}


ASSEMBLY = AssemblySpec(name='wall_ram', params=RamParams, build=build, figures=figures,
                        controller_settings=controller_settings)
