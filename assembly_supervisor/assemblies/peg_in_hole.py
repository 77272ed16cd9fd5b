"""The multi-tier peg-in-hole automaton (thesis 5.5, Fig. 5.4-5.10).

States M1..M(n+1), S1..Sn, ACCEPT (14 for six layers), plus APPROACH (to above the first
layer before M1) and FAILED. One Search and one Move behaviour serve every layer, as the
thesis' SEARCH(layer) and MOVE(layer); the memory holds `layer`, `z0`, the search variables
and the boundaries. Events:
- "found hole" (S_i, search initialization or search, press established): Fz drops below
  found_hole_force_n -> z0 = Z, layer++, M_(i+1); also when Z falls drop_detect_m below
  the surface S_i started on (then z0 = that surface).
- "contacted layer" (M_i): Fz above contact_force_n -> if z0 - Z > genuine_descent_m the
  last "found hole" was genuine: reset the search, S_i (ACCEPT after the last layer); else it
  was false: layer--, back to S_(i-1), the search continuing where it stopped.
- "holes aligned" (M_2..M_n): z0 - Z > layer thickness + aligned_margin_m -> z0 -= thickness,
  layer++, M_(i+1).
Strategies: 'thesis' (boundary location once, rectangular search at a fixed speed) and
'improved' (known centre: no boundary location; spiral search with pitch and speed adapted
to each layer's clearance).
"""

from dataclasses import dataclass, fields
import math

from adept_common.params import param, ParamError
from adept_sim.fixtures.layers import LAYER_THICKNESS_M
from assembly_supervisor.assemblies.layers import PegKnowledge
from assembly_supervisor.automaton import Automaton, on_status, State, Transition
from assembly_supervisor.behaviours import (Approach, BoundaryLocation, GoTo, Move, PathSearch,
                                            RectangularPath, SpiralPath)
from assembly_supervisor.spec import (AssemblyParams, AssemblySpec,
                                      default_controller_settings, settings_with)

STRATEGIES = ('thesis', 'improved')
# Upper bounds of every force and speed: the JR3 reads 85 N across and a press beyond this
# only breaks layers; searches faster than this skip holes and hit walls hard.
MAX_FORCE_N = 100.0
MAX_SPEED_M_S = 0.2
ZERO_ALLOWED = ('drop_detect_m', 'aligned_margin_m', 'improved_drop_detect_m',
                'improved_aligned_margin_m', 'blocked_share', 'ifc_press_allowance_n')
OUTCOMES = ('assembled', 'no_solution', 'aborted', 'failed')


@dataclass(frozen=True)
class PegParams(AssemblyParams):
    """Every threshold, force and speed of the peg-in-hole automaton (SI units)."""

    strategy: str = param('thesis', 'thesis: boundary location, rectangular search; '
                          'improved: known centre, adapted spiral', choices=STRATEGIES)
    search_force_n: float = 20.0          # press during search initialization and search
    move_force_n: float = 30.0            # press during moves
    # "found hole": Fz falls to about 0 N (thesis), read as a fifth of the 20 N press: a peg
    # that slides into a hole along its rim reads 2-3 N all the way down (measured), which a
    # 1 N threshold misses (the automaton then runs one layer behind the peg) ...
    found_hole_force_n: float = param(4.0, '"found hole": Fz below this (N; thesis: ~0 N)')
    found_hole_time_s: float = 0.010      # ... for this long (a bounce is shorter)
    press_established_n: float = 15.0     # the search press counts once Fz reached this
    # "found hole" also when Z falls this far below the surface the search started on
    # (position validation; 0: off, as the thesis).
    drop_detect_m: float = param(0.0, '"found hole" also on a fall of this much below the '
                                 'searched surface (m; 0: off, thesis)', low=0.0)
    contact_force_n: float = param(30.0, '"contacted layer": Fz above this (N; thesis 30)')
    layer_thickness_m: float = LAYER_THICKNESS_M
    genuine_descent_m: float = 0.006      # thesis code: z0 - Z > 6 mm
    aligned_margin_m: float = param(0.0, '"holes aligned": z0 - Z > thickness + this (m; '
                                    'thesis 0: 11 mm)', low=0.0)
    # The improved strategy's event thresholds (release 0.2's, measured: see README).
    improved_found_hole_force_n: float = 5.0
    improved_drop_detect_m: float = param(0.003, 'improved: position validation of "found '
                                          'hole"', low=0.0)
    improved_contact_force_n: float = 24.0
    improved_aligned_margin_m: float = param(0.002, 'improved: "holes aligned" margin',
                                             low=0.0)
    approach_clearance_m: float = 0.010   # approach height above layer 1
    approach_speed_m_s: float = 0.05
    init_speed_m_s: float = 0.02          # search initialization
    search_speed_m_s: float = 0.010       # thesis strategy: fixed
    search_spacing_m: float = 0.005       # thesis strategy: rectangle growth per leg pair
    # Half side of the searched square: holes reach 42.5 mm + 15 mm of play off the centre.
    search_range_m: float = 0.060
    boundary_speed_m_s: float = 0.015
    boundary_force_n: float = 10.0
    boundary_max_travel_m: float = 0.060
    spiral_pitch_per_clearance: float = 1.6   # improved: pitch = this x radial clearance
    spiral_speed_per_clearance: float = 6.0   # improved: speed = this x clearance per s
    spiral_max_speed_m_s: float = 0.05
    # A search held back this far from its attractor is blocked (the layers above against
    # the container walls); an exhausted search blocked for this share found no reachable
    # hole: no_solution.
    blocked_lag_m: float = 0.015
    blocked_share: float = param(0.05, 'share of an exhausted search spent blocked that '
                                 'makes it no_solution (else failed)', low=0.0, high=1.0)
    ifc_xy_stiffness_n_per_m: float = param(15000.0, 'x-y springs under ifc (no inner servo '
                                            "masks the joints' friction)", low=100.0,
                                            high=50000.0)
    ifc_press_allowance_n: float = param(12.0, 'added to the commanded presses under ifc: the '
                                         "J3 nut's Coulomb friction (identified 12 N), which "
                                         'ifc leaves uncompensated', low=0.0, high=40.0)
    move_timeout_s: float = 20.0
    search_timeout_s: float = 420.0
    total_timeout_s: float = 1800.0

    @classmethod
    def label(cls) -> str:
        """How errors name this set."""
        return 'peg-in-hole'

    def validate(self) -> None:
        """Every number positive and finite; thresholds consistent with the presses."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str):
                continue
            may_be_zero = f.name in ZERO_ALLOWED
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and (value >= 0.0 if may_be_zero else value > 0.0)):
                kind = 'a number >= 0' if may_be_zero else 'a positive number'
                raise ParamError(f'{f.name} must be {kind}, got {value!r}')
        for f in fields(self):
            value, limit = getattr(self, f.name), None
            if f.name.startswith('max_'):       # the common limits: their own ranges
                continue
            if f.name.endswith('_n'):
                limit, unit = MAX_FORCE_N, 'N'
            elif f.name.endswith('_m_s'):
                limit, unit = MAX_SPEED_M_S, 'm/s'
            if limit is not None and value > limit:
                raise ParamError(f'{f.name} must be at most {limit:g} {unit}, got {value!r}')
        for prefix in ('', 'improved_'):
            found = getattr(self, f'{prefix}found_hole_force_n')
            contact = getattr(self, f'{prefix}contact_force_n')
            if found >= self.press_established_n:
                raise ParamError(f'{prefix}found_hole_force_n must be below '
                                 'press_established_n')
            if contact > self.move_force_n:
                raise ParamError(f'{prefix}contact_force_n must not exceed move_force_n (the '
                                 'press alone must trigger "contacted layer")')
        if self.press_established_n > self.search_force_n:
            raise ParamError('press_established_n must not exceed search_force_n')

    def pick(self, name: str) -> float:
        """Return the strategy's value of a threshold that the improved strategy changes."""
        return getattr(self, f'improved_{name}' if self.strategy == 'improved' else name)


def peg_in_hole_automaton(knowledge: PegKnowledge, params: PegParams) -> Automaton:
    """Build the automaton for a task of knowledge.layers layers."""
    n = knowledge.layers
    p = params
    improved = p.strategy == 'improved'

    def search_path(ctx):
        if not improved:
            return RectangularPath(p.search_spacing_m, p.search_range_m)
        clearance = knowledge.clearances[ctx.memory['layer'] - 1]
        return SpiralPath(p.spiral_pitch_per_clearance * clearance, p.search_range_m)

    def search_speed(ctx):
        if not improved:
            return p.search_speed_m_s
        clearance = knowledge.clearances[ctx.memory['layer'] - 1]
        return min(p.spiral_max_speed_m_s, p.spiral_speed_per_clearance * clearance)

    found_hole_n = p.pick('found_hole_force_n')
    drop_detect_m = p.pick('drop_detect_m')
    contact_n = p.pick('contact_force_n')
    aligned_margin_m = p.pick('aligned_margin_m')
    # Under ifc nothing compensates the J3 nut's friction: the commanded presses carry it, so
    # that the sensed presses are the thesis' 20 N and 30 N.
    extra = p.ifc_press_allowance_n if p.controller == 'ifc' else 0.0
    search_force_n, move_force_n = p.search_force_n + extra, p.move_force_n + extra
    search = PathSearch(search_path, speed_m_s=search_speed, force_n=search_force_n,
                        established_n=p.press_established_n, low_n=found_hole_n,
                        blocked_lag_m=p.blocked_lag_m)

    def init_target(ctx):
        variables = ctx.memory.get('search')
        if variables is None:               # a fresh search starts at its centre
            centre = knowledge.first_hole if ctx.memory['layer'] == 1 \
                else ctx.memory.get('centre', knowledge.centre)
            ctx.memory['search'] = {'centre': tuple(centre), 's': 0.0}
            return centre
        return search.current_point(ctx)    # resume where the search stopped

    init = GoTo(init_target, speed_m_s=p.init_speed_m_s, force_n=search_force_n,
                established_n=p.press_established_n, low_n=found_hole_n)
    boundary = BoundaryLocation(speed_m_s=p.boundary_speed_m_s, force_n=p.boundary_force_n,
                                max_travel_m=p.boundary_max_travel_m)
    move = Move(move_force_n)
    approach = Approach(lambda ctx: (*knowledge.approach,
                                     knowledge.layer1_top_z + p.approach_clearance_m, 0.0),
                        speed_m_s=p.approach_speed_m_s)

    def dropped(ctx):
        return drop_detect_m > 0.0 and ctx.z < ctx.memory['surface_z'] - drop_detect_m

    def found_hole(ctx):
        # The force drop of the thesis, or (position validation) a fall below the surface:
        # a peg that drops before its press is established shows no force transition.
        return ctx.behaviour.lost_contact_for(ctx) >= p.found_hole_time_s or dropped(ctx)

    def on_found_hole(ctx):
        ctx.memory['z0'] = ctx.memory['surface_z'] if dropped(ctx) else ctx.z
        ctx.memory['layer'] += 1
        ctx.memory['found_holes'] = ctx.memory.get('found_holes', 0) + 1

    def descent(ctx):
        return ctx.memory['z0'] - ctx.z

    def contacted(ctx):
        return ctx.fz > contact_n

    def genuine(ctx):
        return descent(ctx) > p.genuine_descent_m

    def on_contact(ctx):
        if genuine(ctx):
            ctx.memory['search'] = None        # reset the search variables
        else:
            ctx.memory['layer'] -= 1           # the last "found hole" was false
            ctx.memory['false_events'] = ctx.memory.get('false_events', 0) + 1

    def aligned(ctx):
        return descent(ctx) > p.layer_thickness_m + aligned_margin_m

    def on_aligned(ctx):
        ctx.memory['z0'] -= p.layer_thickness_m
        ctx.memory['layer'] += 1
        ctx.memory['aligned_events'] = ctx.memory.get('aligned_events', 0) + 1

    def guard_values(ctx):
        values = {'layer': ctx.memory.get('layer')}
        if ctx.memory.get('z0') is not None:
            values['z0'] = ctx.memory['z0']
            values['descent'] = descent(ctx)
        return values

    def fail(reason):
        def action(ctx):
            ctx.memory['reason'] = ctx.memory.get('reason') or reason(ctx)
        return action

    def blocked_share(ctx):
        variables = ctx.memory.get('search') or {}
        return variables.get('blocked_s', 0.0) / max(variables.get('searched_s', 0.0), 1e-9)

    def blocked(ctx):
        return blocked_share(ctx) > p.blocked_share

    def search_values(ctx):
        return dict(guard_values(ctx), blocked_share=round(blocked_share(ctx), 3))

    def on_exhausted(ctx):
        layer = ctx.memory['layer']
        if blocked(ctx):
            ctx.memory['reason'] = (
                f'no reachable hole on layer {layer}: the peg was held back from its search '
                f'path over {100 * blocked_share(ctx):.0f}% of the search (the layers above '
                f'stop against the container walls); the configuration has no solution')
        else:
            ctx.memory['reason'] = (f'no hole found on layer {layer} within '
                                    f'{p.search_range_m * 1e3:.0f} mm')
        ctx.memory['blocked_share'] = round(blocked_share(ctx), 3)

    def start(ctx):
        ctx.memory.update(layer=1, z0=None, search=None, boundary_done=False,
                          false_events=0, found_holes=0, aligned_events=0, reason='')

    states = [State('APPROACH', approach, on_enter=start, timeout_s=p.move_timeout_s,
                    transitions=[on_status('arrived', ('M1',))])]
    for i in range(1, n + 2):
        transitions = []
        if i == 1:
            transitions.append(Transition('contacted layer', contacted, ('S1',),
                                          action=lambda ctx: ctx.memory.update(search=None),
                                          values=guard_values))
        else:
            ahead = f'S{i}' if i <= n else 'ACCEPT'
            back = f'S{i - 1}'
            transitions.append(Transition(
                'contacted layer', contacted, (ahead, back), action=on_contact,
                choose=lambda ctx, i=i, ahead=ahead, back=back:
                    ahead if ctx.memory['layer'] == i else back,
                values=guard_values))
            if i <= n:
                transitions.append(Transition('holes aligned', aligned, (f'M{i + 1}',),
                                              action=on_aligned, values=guard_values))
        states.append(State(f'M{i}', move, transitions=transitions,
                            timeout_s=p.move_timeout_s))
    for i in range(1, n + 1):
        found = Transition('found hole', found_hole, (f'M{i + 1}',), action=on_found_hole,
                           values=guard_values)
        exhausted = on_status('exhausted', ('NO_SOLUTION', 'FAILED'),
                              event='search exhausted', action=on_exhausted,
                              choose=lambda ctx: 'NO_SOLUTION' if blocked(ctx) else 'FAILED',
                              values=search_values)
        substates = [
            State('search_initialization', init, transitions=[
                found, on_status('arrived', ('search',))]),
            State('search', search, transitions=[found, exhausted])]
        if i > 1:                   # condition P: not S1, boundary not located before
            substates.insert(0, State('boundary_location', boundary, transitions=[
                on_status('located', ('search_initialization',),
                          action=lambda ctx: ctx.memory.update(boundary_done=True),
                          values=lambda ctx: {'centre': list(ctx.memory['centre'])}),
                on_status('failed', ('FAILED',), event='boundary not found')]))

        def initial(ctx, i=i):
            needs_boundary = i > 1 and not ctx.memory['boundary_done'] \
                and knowledge.centre is None
            return 'boundary_location' if needs_boundary else 'search_initialization'
        states.append(State(f'S{i}', substates=substates, initial=initial,
                            timeout_s=p.search_timeout_s,
                            on_enter=lambda ctx: ctx.memory.update(surface_z=ctx.z)))
    states.append(State('ACCEPT', outcome='assembled'))
    states.append(State('NO_SOLUTION', outcome='no_solution'))
    states.append(State('FAILED', outcome='failed'))
    return Automaton('peg_in_hole', states, 'APPROACH', OUTCOMES,
                     timeout_s=p.total_timeout_s)


def controller_settings(params: PegParams) -> dict:
    """Return the peg's gains: the default ones, stiffer x-y springs under ifc."""
    if params.controller != 'ifc':
        return default_controller_settings(params)
    k_xy = params.ifc_xy_stiffness_n_per_m
    b_xy = 150.0 * math.sqrt(k_xy / 2000.0)       # the default's ratio on the same inertia
    defaults = default_controller_settings(params)
    return settings_with(k_vir=[k_xy, k_xy] + defaults['k_vir'][2:],
                         b_vir=[b_xy, b_xy] + defaults['b_vir'][2:])


def peg_figures(automaton: Automaton) -> dict:
    """Peg-in-hole figures: search time per layer, boundary location, false events."""
    memory = automaton.memory
    per_layer = {}
    for name, seconds in automaton.time_in.items():
        if name.startswith('S') and name[1:].isdigit():
            per_layer[name[1:]] = round(seconds, 3)
    boundary = sum(v for k, v in automaton.time_in_leaf.items()
                   if k.endswith('/boundary_location'))
    return {'search_time_per_layer_s': per_layer,
            'boundary_location_s': round(boundary, 3),
            'false_events_recovered': int(memory.get('false_events', 0)),
            'holes_aligned_events': int(memory.get('aligned_events', 0)),
            'found_hole_events': int(memory.get('found_holes', 0)),
            'layer_reached': memory.get('layer')}


def build(task, params: PegParams) -> Automaton:
    """Build the automaton of a PegInHoleTask (what the node and the offline runner use)."""
    knowledge = PegKnowledge.from_task(task, known_centre=params.strategy == 'improved')
    return peg_in_hole_automaton(knowledge, params)


ASSEMBLY = AssemblySpec(name='peg_in_hole', params=PegParams, build=build,
                        figures=peg_figures, controller_settings=controller_settings,
                        description='multi-tier peg-in-hole (thesis 5.5)')
