"""The peg-in-maze automaton (thesis 5.6, Fig. 5.6.2).

Rotational search, layer identification, backtracking, giving up.

The supervisor knows what the thesis' controller knew: the first hole, the container, the
layer thickness, that layers 1 and 6 are C; never the configuration. It tracks the depth from
the peg's height (the layer tops are known: depth j = the key level with layer j, the tip on
layer j + 1) and remembers, per depth, the key directions searched and, per layer, the type it
identified. States:
- APPROACH (over the first hole), then SEARCH: search initialization (to the first hole, or
  the known centre below it) and a spiral search whose yaw sweeps a few degrees around the
  key's direction (near 0 or 180 deg, as the thesis tracked it); "found hole" -> MOVE.
  Beyond the thesis: "key bears alone" (the centre of pressure out along the key: over an
  SS hole whose slot points the other way) -> a small probe spiral there; no hole in it ->
  "key blocked over a hole", decided as an exhausted search, and the next search at this
  depth starts there.
- MOVE: press down; "contacted layer" -> SEARCH at the new depth (ACCEPT past layer 6;
  back to the same search when the peg did not go down a layer: a false "found hole").
- a search exhausted -> DECIDE at depth j (thesis 5.6.3): layer j C -> TURN the key around and
  search again; SS -> NO_SOLUTION; DS -> look at layer j - 1: RAISE the peg level with it
  (a backtrack); C -> TURN there, MOVE down and search again; SS -> NO_SOLUTION.
  An unknown layer is identified first (IDENTIFY, thesis 5.6.2.2), only when the decision
  needs it (the thesis identified layers 2-4 on the way down).
- IDENTIFY: the peg lifted level with the layer and shifted away from its key (thesis), the
  key turned clockwise until the z moment stays above a threshold (no stop within
  identify_range_rad -> C), then counter-clockwise to the other stop; the angle between the
  stops -> SS (narrow) or DS (wide); then back to the key's direction.
- Beyond the thesis, two identifications the run contradicts are mended. A layer read DS
  that refuses the key one way after taking it the other is SS (corrected, in the figures'
  `corrections`): its backtracks would repeat without end. A layer read C in which a turn
  stays blocked after every shift is identified once more, and that verdict decides.
"""

from dataclasses import dataclass, fields
import math

from adept_common.params import param, ParamError
from adept_sim.fixtures.layers import LAYER_THICKNESS_M, PEG_DIAMETER_M
from assembly_supervisor.assemblies.layers import PegKnowledge
from assembly_supervisor.automaton import Automaton, on_status, State, Transition
from assembly_supervisor.behaviours import (Approach, GoTo, Move, SpiralPath, Turn,
                                            YawSweptSearch)
from assembly_supervisor.spec import AssemblyParams, AssemblySpec, settings_with

LAYERS = 6
KNOWN_C = (1, LAYERS)              # the thesis' constraint: top and bottom layers are C
SLOTTED_CLEARANCE_M = (0.058 - PEG_DIAMETER_M) / 2
OUTCOMES = ('assembled', 'no_solution', 'aborted', 'failed')
MAX_FORCE_N = 100.0
MAX_SPEED_M_S = 0.2


@dataclass(frozen=True)
class MazeParams(AssemblyParams):
    """Thresholds, forces, speeds and angles of the peg-in-maze automaton (SI units)."""

    search_force_n: float = 20.0
    move_force_n: float = 30.0
    press_established_n: float = 15.0
    found_hole_force_n: float = param(5.0, '"found hole": Fz below this (N)')
    found_hole_time_s: float = 0.010
    drop_detect_m: float = param(0.003, '"found hole" also on a fall of this much below the '
                                 'searched surface (m)')
    contact_force_n: float = param(24.0, '"contacted layer": Fz above this (N)')
    approach_clearance_m: float = 0.010
    approach_speed_m_s: float = 0.05
    init_speed_m_s: float = 0.02
    search_range_m: float = param(0.045, 'radius of the spiral search around where the '
                                  'peg landed (m): the 30 mm of play, diagonally')
    spiral_pitch_m: float = param(0.006, 'spiral pitch (m): below the 7 mm disc where the '
                                  'peg hangs over a 58 mm hole; the key finds its slot in the '
                                  'probe that "key bears alone" starts there (3 mm took twice '
                                  'as long, and the layer crept out of reach meanwhile)')
    full_search_pitch_m: float = param(0.003, 'the pitch of a search in full, which confirms '
                                       'a give-up resting on a probe (m): with no probe, '
                                       'the spiral alone must put the key into a slot')
    spiral_speed_m_s: float = param(0.021, 'speed along the spiral (m/s)')
    search_yaw_amplitude_rad: float = param(math.radians(4.0), 'rotational search: the yaw '
                                            "sweep's half width around the key direction")
    search_yaw_rate_rad_s: float = param(0.4, 'rotational search: yaw sweep rate')
    turn_rate_rad_s: float = param(0.6, 'turning the key around (180 deg)')
    identify_rate_rad_s: float = param(0.3, 'layer identification: turning rate')
    identify_range_rad: float = param(math.radians(100.0), 'layer identification: no stop '
                                      'within this turn -> C')
    stop_moment_nm: float = param(0.35, 'layer identification: a stop is the z moment above '
                                  'this ...')
    stop_time_s: float = param(0.05, '... for this long (a brush of the rim is shorter)')
    ss_max_width_rad: float = param(math.radians(50.0), 'stops closer than this: SS, else DS '
                                    '(the stops read about 14 deg wider than the slots: SS '
                                    '5 -> 16-35 deg, DS 65 -> 77-94 deg; 50 is between)')
    identify_lift_m: float = param(0.0015, 'the tip this far above the layer below while '
                                   'turning (the key stays inside its layer)')
    identify_shift_m: float = param(0.002, 'before identifying, the peg shifted this far '
                                    'away from its key (thesis: no false contact with the rim)')
    xy_max_distance_m: float = param(0.02, 'the x-y attractor at most this far from the '
                                     'robot (m): caps the pull of a search')
    turn_shift_m: float = param(0.003, 'a turn blocked in a C layer: the peg shifted this far '
                                'away from where the key hit the rim (m), then turning on')
    turn_shifts: int = param(6, 'at most this many shifts per turn', low=1, high=50)
    xy_max_force_n: float = param(40.0, 'the x-y virtual force at most this (N): a key caught '
                                  'in a slot with the stack against a wall is not forced')
    xy_max_speed_m_s: float = param(0.03, 'the NAC model at most this fast along x and y '
                                    '(m/s; 0: no cap): a peg held against a rim and '
                                    'released does not run through the stored pull into '
                                    'the next rim', low=0.0)
    bearing_lever_m: float = param(0.030, 'a search probes where the press acts on the key '
                                   'alone: the centre of pressure this far out along the '
                                   'key (m; the key spans 25.5-34.5 mm) ...')
    bearing_width_m: float = param(0.007, '... within this of its axis (m; a key on the '
                                   'ledge beside an SS slot bears 5-6 mm off it) ...')
    bearing_time_s: float = param(0.05, '... for this long (s; crossing the hole at the '
                                  'spiral speed, the key bore alone 30-60 ms at a time)')
    probe_radius_m: float = param(0.006, 'the probe: a spiral this wide around where the key '
                                  'bore; no hole in it -> the key is blocked over the hole')
    probe_pitch_m: float = param(0.0015, "the probe spiral's pitch (m)")
    staged_radius_m: float = param(0.0225, 'where both ways ended in probes below a C layer '
                                   '(one of them false), each way is searched in full to '
                                   'this radius first, then on to search_range_m (m; 0: '
                                   'one way in full, then the other)', low=0.0)
    move_timeout_s: float = 20.0
    search_timeout_s: float = 300.0
    total_timeout_s: float = 1200.0

    @classmethod
    def label(cls) -> str:
        """How errors name this set."""
        return 'peg-in-maze'

    def validate(self) -> None:
        """Every number positive (0 where it means off), forces and speeds bounded."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str):
                continue
            zero_means_off = f.metadata.get('low') == 0.0
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and (value > 0 or (zero_means_off and value == 0))):
                kind = 'a number >= 0' if zero_means_off else 'a positive number'
                raise ParamError(f'{f.name} must be {kind}, got {value!r}')
            if f.name.startswith('max_'):
                continue
            if f.name.endswith('_n') and value > MAX_FORCE_N:
                raise ParamError(f'{f.name} must be at most {MAX_FORCE_N:g} N, got {value!r}')
            if f.name.endswith('_m_s') and value > MAX_SPEED_M_S:
                raise ParamError(f'{f.name} must be at most {MAX_SPEED_M_S:g} m/s, got '
                                 f'{value!r}')
        if self.found_hole_force_n >= self.press_established_n:
            raise ParamError('found_hole_force_n must be below press_established_n')
        if self.press_established_n > self.search_force_n:
            raise ParamError('press_established_n must not exceed search_force_n')
        if self.contact_force_n > self.move_force_n:
            raise ParamError('contact_force_n must not exceed move_force_n')
        if self.identify_range_rad >= math.pi:
            raise ParamError('identify_range_rad must be below pi (a half turn)')
        if self.ss_max_width_rad >= self.identify_range_rad:
            raise ParamError('ss_max_width_rad must be below identify_range_rad')
        if self.identify_lift_m >= LAYER_THICKNESS_M - 0.009:
            raise ParamError('identify_lift_m must keep the 9 mm key inside its 11 mm layer')


def maze_automaton(knowledge: PegKnowledge, params: MazeParams) -> Automaton:
    """Build the peg-in-maze automaton (six layers)."""
    p = params
    top = knowledge.layer1_top_z
    thickness = LAYER_THICKNESS_M

    def depth_of(z):                  # layers the tip is below the top of: 0..6
        return int(round(min(max((top - z) / thickness, 0.0), LAYERS)))

    def level_z(depth):               # tip level with the bottom of layer `depth`
        return top - depth * thickness

    def key_yaw(ctx):
        return ctx.memory['key_yaw']

    def key_sign(ctx):               # +1: the key along +x, -1: along -x
        return 1 if math.cos(ctx.memory['key_yaw']) > 0 else -1

    def turned_key(yaw):
        """Return the key's direction turned around: 0 <-> +pi, never beyond.

        Over the maze, J4's +-277 deg leave the tool's yaw -195..+350 deg (q1 + q2 is
        73-83 deg there): -x is +180 deg, so that identifying around it (+-100 deg) stays in
        reach. Turning on the same way (-180, then -360) took the yaw to J4's limit, where a
        DS layer's stop lies beyond reach and read as C.
        """
        return 0.0 if math.cos(yaw) < 0 else math.pi

    # --- behaviours --------------------------------------------------------------------
    approach = Approach(lambda ctx: (*knowledge.approach,
                                     top + p.approach_clearance_m, 0.0),
                        speed_m_s=p.approach_speed_m_s)

    def init_target(ctx):
        variables = ctx.memory.get('search')
        if variables is None:
            # Below layer 1: around where the peg landed. The layers it is in slide 30 mm
            # at most, so every reachable point lies within search_range_m of it.
            depth = ctx.memory['depth']
            landed = ctx.memory['landed'].setdefault(depth, tuple(ctx.sense.pose[:2]))
            staged = ctx.memory['staged'].get(depth)
            if staged is not None and key_sign(ctx) in staged['stopped']:
                # This way's staged search in full, on from where it stopped.
                ctx.memory['search'] = dict(staged['stopped'][key_sign(ctx)])
                return search.current_point(ctx)
            # Where the key bore over the hole at this depth (the key the other way now).
            centre = knowledge.first_hole if depth == 0 else \
                ctx.memory['bearing_at'].get(depth, landed)
            ctx.memory['search'] = {'centre': tuple(centre), 's': 0.0}
            return centre
        return search.current_point(ctx)

    init = GoTo(init_target, speed_m_s=p.init_speed_m_s, force_n=p.search_force_n,
                established_n=p.press_established_n, low_n=p.found_hole_force_n)

    def in_full(ctx):
        return key_sign(ctx) in ctx.memory['full'].get(ctx.memory['depth'], ())

    def search_path(ctx):
        if not in_full(ctx):
            return SpiralPath(p.spiral_pitch_m, p.search_range_m)
        staged = ctx.memory['staged'].get(ctx.memory['depth'])
        radius = p.search_range_m if staged is None else staged['radius']
        return SpiralPath(p.full_search_pitch_m, radius)

    def swept_spiral(path_for, memory_key):
        return YawSweptSearch(path_for, yaw_for=key_yaw,
                              amplitude_rad=p.search_yaw_amplitude_rad,
                              rate_rad_s=p.search_yaw_rate_rad_s, speed_m_s=p.spiral_speed_m_s,
                              force_n=p.search_force_n, established_n=p.press_established_n,
                              low_n=p.found_hole_force_n, memory_key=memory_key)

    search = swept_spiral(search_path, 'search')
    probe = swept_spiral(lambda ctx: SpiralPath(p.probe_pitch_m, p.probe_radius_m), 'probe')
    move = Move(p.move_force_n)

    def turn_target(ctx):            # the key around (toward -x counter-clockwise)
        return turned_key(ctx.memory['key_yaw'])

    def hold_level(ctx):
        return level_z(ctx.memory['depth']) + p.identify_lift_m

    turn = Turn(turn_target, rate_rad_s=p.turn_rate_rad_s, z_for=hold_level,
                moment_limit_nm=2.5, stop_s=0.2)

    def shifted_from_rim(ctx):
        yaw = ctx.memory['stop_yaw']
        x, y = ctx.sense.pose[:2]
        return (x - p.turn_shift_m * math.cos(yaw), y - p.turn_shift_m * math.sin(yaw),
                hold_level(ctx), yaw)

    shift = Approach(shifted_from_rim, speed_m_s=p.init_speed_m_s)
    raise_up = Approach(lambda ctx: (*ctx.sense.pose[:2],
                                     level_z(ctx.memory['depth']) + p.identify_lift_m,
                                     ctx.memory['key_yaw']), speed_m_s=p.init_speed_m_s)

    def shifted(ctx):
        # Level with the layer, back where the peg landed at this depth (thesis: to the
        # centre first, not stuck against a rim), shifted away from the key.
        x, y = ctx.memory['landed'].get(ctx.memory['depth'], tuple(ctx.sense.pose[:2]))
        away = -key_sign(ctx) * p.identify_shift_m
        return (x + away, y, level_z(ctx.memory['identifying']) + p.identify_lift_m,
                ctx.memory['key_yaw'])

    level = Approach(shifted, speed_m_s=p.init_speed_m_s)
    ident_z = (lambda ctx: level_z(ctx.memory['identifying']) + p.identify_lift_m)
    clockwise = Turn(lambda ctx: key_yaw(ctx) - p.identify_range_rad,
                     rate_rad_s=p.identify_rate_rad_s, z_for=ident_z,
                     moment_limit_nm=p.stop_moment_nm, stop_s=p.stop_time_s)
    counter = Turn(lambda ctx: key_yaw(ctx) + p.identify_range_rad,
                   rate_rad_s=p.identify_rate_rad_s, z_for=ident_z,
                   moment_limit_nm=p.stop_moment_nm, stop_s=p.stop_time_s)
    back = Turn(key_yaw, rate_rad_s=p.identify_rate_rad_s, z_for=ident_z,
                moment_limit_nm=4.0, stop_s=0.5)

    # --- memory, guards and decisions ------------------------------------------------------
    def start(ctx):
        ctx.memory.update(depth=0, key_yaw=0.0, search=None, types={}, tried={}, landed={},
                          identifications=[], turns=0, backtracks=0, false_events=0,
                          plan=None, identifying=None, reason='', bearing_at={}, probes=0,
                          probed={}, full={}, entered={}, corrections=[],
                          reidentified=[], staged={}, staged_searches=0)

    def key_bearing(ctx):
        """Tell whether the key alone bore the press for bearing_time_s (beyond the thesis).

        Over the hole of an SS layer whose slot points the other way, the peg's body hangs
        over the circle and only its key rests on the layer: the centre of pressure
        (-My/Fz, Mx/Fz about the tool point) moves out along the key, about 30 mm. Layers
        1 and 6 are C: never there.
        """
        variables = ctx.memory['search']
        fz = ctx.fz
        bearing = False
        depth = ctx.memory['depth']
        if 0 < depth < LAYERS - 1 and fz > p.press_established_n and not in_full(ctx):
            mx, my = ctx.sense.tilt
            cx, cy = -my / fz, mx / fz
            yaw = float(ctx.sense.pose[3])
            along = cx * math.cos(yaw) + cy * math.sin(yaw)
            across = -cx * math.sin(yaw) + cy * math.cos(yaw)
            bearing = along > p.bearing_lever_m and abs(across) < p.bearing_width_m
        if not bearing:
            variables['bearing_since'] = None
            return False
        if variables.get('bearing_since') is None:
            variables['bearing_since'] = ctx.sense.t
        return ctx.sense.t - variables['bearing_since'] >= p.bearing_time_s

    def start_probe(ctx):
        ctx.memory['probes'] += 1
        ctx.memory['probe'] = {'centre': tuple(ctx.sense.pose[:2]), 's': 0.0}

    def key_blocked(ctx):
        # The probe found no hole: the slot points the other way, the hole is here.
        depth = ctx.memory['depth']
        ctx.memory['bearing_at'][depth] = ctx.memory['probe']['centre']
        ctx.memory['probed'].setdefault(depth, []).append(key_sign(ctx))

    def found_hole(ctx):
        dropped = ctx.z < ctx.memory['surface_z'] - p.drop_detect_m
        return ctx.behaviour.lost_contact_for(ctx) >= p.found_hole_time_s or dropped

    def contacted(ctx):
        return ctx.fz > p.contact_force_n

    def on_contact(ctx):
        depth = depth_of(ctx.z)
        if depth > ctx.memory['depth']:
            for passed in range(ctx.memory['depth'], depth):
                ctx.memory['staged'].pop(passed, None)
            for layer in range(ctx.memory['depth'] + 1, depth + 1):   # the key went through
                signs = ctx.memory['entered'].setdefault(layer, [])
                if key_sign(ctx) not in signs:
                    signs.append(key_sign(ctx))
            ctx.memory['depth'] = depth
            ctx.memory['search'] = None           # a new layer: a fresh search ...
            ctx.memory['landed'][depth] = tuple(ctx.sense.pose[:2])   # ... around here
        else:
            ctx.memory['false_events'] += 1       # not one layer down: search on

    def after_contact(ctx):
        return 'ACCEPT' if ctx.memory['depth'] >= LAYERS else 'SEARCH'

    def layer_type(ctx, layer):
        if layer in KNOWN_C:
            return 'C'
        return ctx.memory['types'].get(layer)

    def decide(ctx):
        """Choose the next state: thesis 5.6.3's decision tree, a probe's verdict confirmed."""
        return confirmed(ctx, tree(ctx), ctx.memory['depth'])

    def confirmed(ctx, target, depth):
        """Return target, or a full search first where a verdict rests on a probe.

        A probe's "key blocked" may be false (a C rim, a slot's ledge, a stack that holds
        the peg off the hole). Before giving up (NO_SOLUTION, FAILED) the direction a probe
        ended is searched in full, with no probe: the thesis' search, from its centre, at
        full_search_pitch_m; with the key turned (in a C layer), or back through a DS layer
        from the C layer above it, when the probe was the other way's. Before a run fails
        for no hole below a C layer either way, each way not yet searched in full is: where
        the other way rested on a probe, this way first, from where the peg landed, and
        the probed way after it (its probe's point was false where this way's search ran
        out); where this way ended in a probe too, one of the two was false, and both ways
        are searched in full by stages (next_stage).
        """
        if target not in ('NO_SOLUTION', 'FAILED'):
            return target
        probed = ctx.memory['probed'].setdefault(depth, [])
        full = ctx.memory['full'].setdefault(depth, [])
        sign = key_sign(ctx)
        here = layer_type(ctx, depth)
        staged = ctx.memory['staged'].get(depth)
        if staged is not None and depth == ctx.memory['depth']:
            return next_stage(ctx, staged, full, sign, target)
        if depth != ctx.memory['depth']:            # level with the layer above: go back down
            if sign not in probed:
                return target
            probed.remove(sign)
            full.append(sign)
            ctx.memory['reason'] = ''
            return 'MOVE'
        if -sign in probed and here == 'C':
            # This way, searched from where the other way's probe ended, ran out with no
            # hole (the probe's point was false), or ended in a probe of its own (one of
            # the two was false). This way is searched in full first, from where the peg
            # landed, with no turn; the probed way after it. Turning back first searched
            # the wrong way in full, which pushed the layer below out of reach: seed 5027
            # (this way's search ran out) and seed 5018 (this way's probe was the false
            # one). One search in full covers this way's probe too. Where both ways ended
            # in probes, nothing tells the false one: both ways are searched in full to
            # staged_radius_m first, this way first (next_stage).
            both = sign in probed
            probed.remove(-sign)
            if both:
                probed.remove(sign)
            ctx.memory['bearing_at'].pop(depth, None)
            ctx.memory['search'] = None
            if both and p.staged_radius_m > 0:
                ctx.memory['staged'][depth] = {
                    'radius': min(p.staged_radius_m, p.search_range_m), 'reached': {},
                    'stopped': {}}
                ctx.memory['staged_searches'] += 1
            return search_in_full(ctx, full, sign)
        if sign in probed:                          # this way again, in full from its centre
            probed.remove(sign)
            return search_in_full(ctx, full, sign)
        if -sign in probed and here == 'DS' and layer_type(ctx, depth - 1) == 'C':
            # The other way rested on a probe too: back up to the C layer above, turn the
            # key there and come down to search that way in full (seed 7008).
            probed.remove(-sign)
            full.append(-sign)
            ctx.memory['reason'] = ''
            return backtrack(ctx, depth)
        if target == 'FAILED' and here == 'C' and depth >= 1:
            # No hole below a C layer either way: each way is searched in full before the
            # run fails (a 6 mm spiral can pass a hole by).
            if sign not in full:
                return search_in_full(ctx, full, sign)
            if -sign not in full:
                return turn_to_search_in_full(ctx, full, -sign)
        return target

    def next_stage(ctx, staged, full, sign, target):
        """Return the next state of a staged search in full, this way's ring ended.

        Beyond the thesis. Where both ways ended in probes below a C layer, one probe was
        false and nothing tells which (the probes' points and the hole lie 10-30 mm apart
        either way). One way searched in full first (about 100 s at the full pitch) can push
        the layer below out of reach before the other is tried: seed 5005 with the later way
        first, seed 5018 with the other. So each way is searched in full to
        staged_radius_m (about a quarter of the area, 20 s), the other way after a turn;
        then each on to search_range_m, where it stopped (this way first, without a turn).
        """
        radius = staged['radius']
        staged['reached'][sign] = radius
        staged['stopped'][sign] = dict(ctx.memory['search'])
        if staged['reached'].get(-sign, 0.0) < radius:
            return turn_to_search_in_full(ctx, full, -sign)
        if radius < p.search_range_m:
            staged['radius'] = p.search_range_m
            ctx.memory['reason'] = ''
            return 'SEARCH'
        del ctx.memory['staged'][ctx.memory['depth']]
        return target

    def search_in_full(ctx, full, sign):
        """Search again with the key this way, in full from the search's centre."""
        full.append(sign)
        if ctx.memory['search'] is not None:
            ctx.memory['search']['s'] = 0.0
        ctx.memory['reason'] = ''
        return 'SEARCH'

    def turn_to_search_in_full(ctx, full, sign):
        """Turn the key (in a C layer) to point `sign`, then search that way in full."""
        if sign not in full:
            full.append(sign)
        ctx.memory['plan'] = None
        ctx.memory['reason'] = ''
        return 'TURN'

    def backtrack(ctx, depth):
        """Back up level with the C layer above depth's DS layer, to turn there and return."""
        ctx.memory['backtracks'] += 1
        ctx.memory['depth'] = depth - 1
        ctx.memory['plan'] = 'turn_and_return'
        return 'RAISE'

    def direction(sign):
        return '+x' if sign > 0 else '-x'

    def refused_by_ds(ctx, depth, sign):
        """Return NO_SOLUTION, or None: a DS identification the search contradicts.

        Beyond the thesis. Layer depth + 1 refused the key pointing `sign` (the search at
        depth exhausted) after taking it the other way: a DS layer takes it both ways, so
        the layer is SS and its identification was false (a 30.6 deg SS read as DS, then the
        backtrack through it, the turn above and the way back down went on without end).
        Corrected to SS; where the key the other way was refused below it, no solution.
        """
        below = depth + 1
        entered = ctx.memory['entered'].get(below, [])
        corrected = any(c['layer'] == below for c in ctx.memory['corrections'])
        if not (corrected or ctx.memory['types'].get(below) == 'DS') or \
                -sign not in entered or sign in entered:
            return None
        if not corrected:
            ctx.memory['types'][below] = 'SS'
            ctx.memory['corrections'].append({'layer': below, 'from': 'DS', 'to': 'SS'})
        if -sign not in ctx.memory['tried'].get(str(below), ()):
            return None                           # that way below it is not searched yet
        ctx.memory['reason'] = (
            f'no solution: layer {below + 1} does not take the key pointing '
            f'{direction(-sign)}, and layer {below} holds it that way (SS: identified DS, '
            f'but it refused the key pointing {direction(sign)} after taking it '
            f'{direction(-sign)})')
        return 'NO_SOLUTION'

    def tree(ctx):
        depth = ctx.memory['depth']
        sign = key_sign(ctx)
        tried = ctx.memory['tried'].setdefault(str(depth), [])
        if sign not in tried:
            tried.append(sign)
        if depth == 0:
            ctx.memory['reason'] = 'no hole found on layer 1'
            return 'FAILED'
        verdict = refused_by_ds(ctx, depth, sign)
        if verdict is not None:
            return verdict
        here = layer_type(ctx, depth)
        if here is None:
            ctx.memory['identifying'] = depth
            return 'IDENTIFY'
        if here == 'C':
            if len(tried) == 2:
                ctx.memory['reason'] = (f'no hole found on layer {depth + 1} with the key '
                                        'either way')
                return 'FAILED'
            ctx.memory['plan'] = 'turn'
            return 'TURN'
        if here == 'SS':
            ctx.memory['reason'] = (
                f'no solution: layer {depth + 1} does not take the key pointing '
                f'{direction(sign)}, and layer {depth} (SS) holds it that way')
            return 'NO_SOLUTION'
        if len(tried) == 2:
            ctx.memory['reason'] = (f'no hole found on layer {depth + 1} with the key '
                                    'either way')
            return 'FAILED'
        above = layer_type(ctx, depth - 1) if depth > 1 else 'C'
        if above is None:
            ctx.memory['identifying'] = depth - 1
            ctx.memory['backtracks'] += 1
            return 'IDENTIFY'
        if above == 'C':                          # back up level with it, then turn
            return backtrack(ctx, depth)
        return decide_above(ctx, depth - 1, above)

    def after_identified(ctx):
        """Back from IDENTIFY: at the identified layer's level; decide from there."""
        layer = ctx.memory['identifying']
        ctx.memory['identifying'] = None
        kind = ctx.memory['types'][layer]
        if ctx.memory.pop('reidentifying', False):
            return after_reidentified(ctx, layer, kind)
        if layer == ctx.memory['depth']:
            return decide(ctx)
        # The layer above the DS one: the peg is level with it now.
        ctx.memory['depth'] = layer
        if kind == 'C':
            ctx.memory['plan'] = 'turn_and_return'
            return 'TURN'
        return confirmed(ctx, decide_above(ctx, layer, kind), layer + 1)

    def decide_above(ctx, layer, kind):
        # The layer above a DS one is not C: nothing can turn the key.
        sign = key_sign(ctx)
        if kind == 'SS':
            ctx.memory['reason'] = (
                f'no solution: layer {layer + 2} does not take the key pointing '
                f'{direction(sign)}; layer {layer + 1} (DS) cannot turn it around '
                f'and layer {layer} (SS) holds it that way')
            return 'NO_SOLUTION'
        ctx.memory['reason'] = f'layers {layer} and {layer + 1} both identified as DS'
        return 'FAILED'

    def on_turned(ctx):
        ctx.memory['turn_blocks'] = 0
        ctx.memory['key_yaw'] = turned_key(ctx.memory['key_yaw'])
        ctx.memory['turns'] += 1
        ctx.memory['search'] = None

    def turn_blocked(ctx):
        ctx.memory['turn_blocks'] = ctx.memory.get('turn_blocks', 0) + 1

    def after_blocked_turn(ctx):
        """Shift and turn on; after turn_shifts shifts, identify the layer once more.

        In a C layer the key (34.5 mm) clears the 37 mm rim only with the peg near the
        hole's centre: shifted away from where it hit, the turn goes on (beyond the thesis).
        A layer that still stops the key may not be C: an SS whose stop went unfelt read as
        C once (seed 5037); it is identified again, and that verdict decides.
        """
        if ctx.memory['turn_blocks'] <= p.turn_shifts:
            return 'SHIFT'
        depth = ctx.memory['depth']
        if depth not in KNOWN_C and depth not in ctx.memory['reidentified']:
            ctx.memory['reidentified'].append(depth)
            ctx.memory['turn_blocks'] = 0
            ctx.memory['identifying'] = depth
            ctx.memory['reidentifying'] = True
            return 'IDENTIFY'
        ctx.memory['reason'] = (f'the key would not turn around in layer {depth} '
                                f'(identified {layer_type(ctx, depth)}) after '
                                f'{p.turn_shifts} shifts')
        return 'FAILED'

    def after_reidentified(ctx, layer, kind):
        """Decide from a layer identified again after a blocked turn in it."""
        plan = ctx.memory['plan']
        if kind == 'C':
            ctx.memory['reason'] = (f'the key would not turn around in layer {layer} '
                                    f'(identified C twice) after {p.turn_shifts} shifts')
            return 'FAILED'
        ctx.memory['plan'] = None
        if plan == 'turn_and_return':              # backtracking from the layer below
            return confirmed(ctx, decide_above(ctx, layer, kind), layer + 1)
        return decide(ctx)

    def after_turn(ctx):
        plan, ctx.memory['plan'] = ctx.memory['plan'], None
        return 'MOVE' if plan == 'turn_and_return' else 'SEARCH'

    def identified(kind):
        def action(ctx):
            layer = ctx.memory['identifying']
            first = ctx.memory.pop('first_stop', None)
            width = None
            if kind is None:                       # two stops: their angle
                width = abs(ctx.memory['stop_yaw'] - first)
                found = 'SS' if width < p.ss_max_width_rad else 'DS'
            else:
                found = kind
            ctx.memory['types'][layer] = found
            ctx.memory['identifications'].append(
                {'layer': layer, 'type': found,
                 'width_deg': None if width is None else round(math.degrees(width), 1)})
        return action

    def note_first_stop(ctx):
        ctx.memory['first_stop'] = ctx.memory['stop_yaw']

    def values(ctx):
        return {'depth': ctx.memory.get('depth'), 'z': round(ctx.z, 5),
                'key_yaw_deg': round(math.degrees(ctx.memory.get('key_yaw', 0.0)), 1)}

    decisions = ('TURN', 'NO_SOLUTION', 'FAILED', 'IDENTIFY', 'RAISE', 'SEARCH', 'MOVE')
    found = Transition('found hole', found_hole, ('MOVE',), values=values)
    identify_states = [
        State('level', level, transitions=[on_status('arrived', ('clockwise',))]),
        State('clockwise', clockwise, transitions=[
            on_status('blocked', ('counter_clockwise',), event='stop', action=note_first_stop),
            on_status('arrived', decisions, event='no stop: C', action=identified('C'),
                      choose=after_identified, values=values)]),
        State('counter_clockwise', counter, transitions=[
            on_status('blocked', ('back',), event='stop', action=identified(None)),
            # Past the first stop by more than a slot allows: that stop was false.
            on_status('arrived', ('back',), event='one stop only: C',
                      action=identified('C'))]),
        State('back', back, transitions=[
            on_status('arrived', decisions, event='identified', choose=after_identified,
                      values=values),
            on_status('blocked', decisions, event='identified', choose=after_identified,
                      values=values)])]
    states = [
        State('APPROACH', approach, on_enter=start, timeout_s=p.move_timeout_s,
              transitions=[on_status('arrived', ('MOVE',))]),
        State('SEARCH', timeout_s=p.search_timeout_s,
              on_enter=lambda ctx: ctx.memory.update(surface_z=ctx.z), substates=[
                  State('search_initialization', init, transitions=[
                      found, on_status('arrived', ('search',))]),
                  State('search', search, transitions=[
                      found, on_status('exhausted', decisions, event='search exhausted',
                                       choose=decide, values=values),
                      Transition('key bears alone', key_bearing, ('probe',),
                                 action=start_probe, values=values)]),
                  State('probe', probe, transitions=[
                      found, on_status('exhausted', decisions, event='key blocked over a hole',
                                       action=key_blocked, choose=decide, values=values)])]),
        State('MOVE', move, timeout_s=p.move_timeout_s, transitions=[
            Transition('contacted layer', contacted, ('SEARCH', 'ACCEPT'), action=on_contact,
                       choose=after_contact, values=values)]),
        State('TURN', turn, timeout_s=p.move_timeout_s, transitions=[
            on_status('arrived', ('SEARCH', 'MOVE'), event='turned around', action=on_turned,
                      choose=after_turn, values=values),
            on_status('blocked', ('SHIFT', 'IDENTIFY', 'FAILED'), event='turn blocked',
                      action=turn_blocked, choose=after_blocked_turn, values=values)]),
        State('SHIFT', shift, timeout_s=p.move_timeout_s, transitions=[
            on_status('arrived', ('TURN',), event='shifted away from the rim',
                      values=values)]),
        State('RAISE', raise_up, timeout_s=p.move_timeout_s, transitions=[
            on_status('arrived', ('TURN',), event='level with the layer above',
                      values=values)]),
        State('IDENTIFY', timeout_s=identify_timeout_s(p), substates=identify_states),
        State('ACCEPT', outcome='assembled'),
        State('NO_SOLUTION', outcome='no_solution'),
        State('FAILED', outcome='failed'),
    ]
    return Automaton('peg_in_maze', states, 'APPROACH', OUTCOMES, timeout_s=p.total_timeout_s)


def maze_figures(automaton: Automaton) -> dict:
    """Layers identified (type per layer), identifications, backtracks, turns, false events."""
    memory = automaton.memory
    types = memory.get('types', {})
    return {'layers_identified': {str(k): v for k, v in sorted(types.items())},
            'identifications': list(memory.get('identifications', [])),
            'backtracks': int(memory.get('backtracks', 0)),
            'turns': int(memory.get('turns', 0)),
            'depth_reached': memory.get('depth'),
            'false_events_recovered': int(memory.get('false_events', 0)),
            'probes': int(memory.get('probes', 0)),
            'full_searches': sum(len(signs) for signs in memory.get('full', {}).values()),
            'staged_searches': int(memory.get('staged_searches', 0)),
            'corrections': list(memory.get('corrections', [])),
            'search_time_s': round(automaton.time_in.get('SEARCH', 0.0), 3),
            'identify_time_s': round(automaton.time_in.get('IDENTIFY', 0.0), 3)}


def identify_timeout_s(p: MazeParams) -> float:
    """Return how long one layer identification may take before the run fails (s).

    The longest one: the level move (within move_timeout_s), a false stop at the end of the
    clockwise turn (one range), counter-clockwise from there to the range the other way
    (two) and back to the key's direction (one): four ranges at identify_rate_rad_s. At
    move_timeout_s alone (20 s) an identification of a C layer with a false stop about 75 deg
    ran out in its turn back (seed 7110, 2026-12-22).
    """
    return p.move_timeout_s + 4.0 * p.identify_range_rad / p.identify_rate_rad_s


def controller_settings(params: MazeParams) -> dict:
    """Return the default gains with the x-y attractor distance and force capped.

    The yaw spring stays 5 N m/rad (the key's stops read as z moments). xy_max_distance_m
    and xy_max_force_n cap the pull of a search path beyond where the stack lets the peg go
    (with the defaults, 0.05 m and 100 N, a stack against the container walls with the key
    in a slot tripped the break-away: 271 N for a step). xy_max_speed_m_s, when set, caps
    the model's speed: released from a rim at the 20 mm cap, it ran at 60-80 mm/s into the
    next rim (476 N of contact normal, the break-away tripped; seed 7014). 30 mm/s by
    default, with bearing_width_m 7 mm (the README's peg-in-maze figures).
    """
    d, f, v = params.xy_max_distance_m, params.xy_max_force_n, params.xy_max_speed_m_s
    return settings_with(max_distance=[d, d, 0.05, 0.5], max_wrench=[f, f, 150.0, 4.0],
                         max_model_speed=[v, v, 0.0, 0.0])


def build(task, params: MazeParams) -> Automaton:
    """Build the automaton of a PegInMazeTask: from its layout only, never its layer types."""
    return maze_automaton(PegKnowledge.from_task(task.layout, known_centre=True), params)


ASSEMBLY = AssemblySpec(name='peg_in_maze', params=MazeParams, build=build,
                        figures=maze_figures, controller_settings=controller_settings,
                        description='peg-in-maze (thesis 5.6)')
