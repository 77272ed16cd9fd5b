"""The peg-in-maze fixture (thesis 5.6): configurations, the oracle, the slotted holes, the key."""

import itertools
import json
import math

import numpy as np
import pytest

from adept_common.params import ParamError
from adept_sim.fixtures.geometry import (hole_fits_plate, inside_outline, ordered_outline,
                                         outlined_plate_pieces)
from adept_sim.fixtures.layers import (build_stack, CONTAINER_CENTRE_M, LAYER_SIZE_M,
                                       LAYER_THICKNESS_M, layered_task, TaskError)
from adept_sim.fixtures.peg_in_hole import peg_in_hole_task
from adept_sim.fixtures.peg_in_maze import (all_configurations, FIXTURE, KEY_TIP_M,
                                            keyed_passage_slack, KEYED_PEG, keyed_slack, Layer,
                                            layer_outline, maze_task, MazeError, oracle,
                                            parse_configuration, PegInMazeTask)

pytestmark = pytest.mark.unit


def polygon_area(points) -> float:
    x, y = np.array(points).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


@pytest.mark.parametrize('text, message', [
    ('C,SS+,C,DS,SS-', 'has 6 layers'),
    ('SS+,C,C,DS,SS-,C', 'top and bottom layers must be C'),
    ('C,SS,C,DS,SS-,C', 'needs its slot direction'),
    ('C,DS+,C,SS+,SS-,C', 'the others none'),
    ('C,SS+,C,XX,SS-,C', 'is not one of'),
    ('C,SS+,DS,DS,SS-,C', 'two SS, one DS and one C'),
])
def test_bad_configurations_are_refused_with_the_reason(text, message):
    with pytest.raises(MazeError, match=message):
        parse_configuration(text)
    with pytest.raises(ParamError, match=message):
        FIXTURE.params.create(configuration=text)


def test_there_are_48_configurations_and_the_oracle_agrees_with_the_hand_rule():
    configurations = all_configurations()
    assert len(set(configurations)) == 48
    for text in configurations:
        layers = parse_configuration(text)
        ss = [i for i, layer in enumerate(layers) if layer.kind == 'SS']
        opposite = layers[ss[0]].direction != layers[ss[1]].direction
        c_between = any(layers[i].kind == 'C' for i in range(ss[0] + 1, ss[1]))
        # Futile exactly when the two slots point opposite ways and no C layer between them
        # lets the key turn around (the key turns freely above the stack, layer 1 is C).
        assert oracle(text)['solvable'] == (not opposite or c_between), text
    assert sum(oracle(t)['solvable'] for t in configurations) == 32


@pytest.mark.parametrize('text, solvable, turn', [
    ('C,SS+,C,DS,SS-,C', True, 'turn at 3'),         # the thesis' backtracking case
    ('C,SS-,C,SS+,DS,C', True, 'turn at 3'),
    ('C,DS,SS+,C,SS-,C', True, 'turn at 4'),
    ('C,SS+,SS+,DS,C,C', True, None),
    ('C,C,DS,SS-,SS-,C', True, None),
    ('C,SS+,DS,SS-,C,C', False, None),
    ('C,C,SS+,SS-,DS,C', False, None),
])
def test_oracle_on_hand_worked_configurations(text, solvable, turn):
    verdict = oracle(text)
    assert verdict['solvable'] is solvable
    if solvable:
        assert verdict['path'][-1] == 'down to 6'
        turns = [m for m in verdict['path'] if m.startswith('turn') and m != 'turn at 0']
        assert turns == ([turn] if turn else [])
    else:
        assert 'point opposite ways' in verdict['reason']


@pytest.mark.parametrize('layer, inside, outside', [
    (Layer('C'), [(KEY_TIP_M, 0.0), (0.0, KEY_TIP_M), (-0.036, 0.0)], [(0.0, 0.0375)]),
    (Layer('SS', 1), [(KEY_TIP_M, 0.0), (KEY_TIP_M, 0.0075), (0.0, 0.0285)],
     [(-KEY_TIP_M, 0.0), (0.0, KEY_TIP_M), (0.031, 0.0085), (0.0, 0.0292)]),
    (Layer('SS', -1), [(-KEY_TIP_M, 0.0)], [(KEY_TIP_M, 0.0)]),
    (Layer('DS'), [(KEY_TIP_M, 0.0), (-KEY_TIP_M, 0.0),
                   (0.035 * math.cos(math.radians(40)), 0.035 * math.sin(math.radians(40)))],
     [(0.0, KEY_TIP_M), (0.035 * math.cos(math.radians(50)),
                         0.035 * math.sin(math.radians(50)))]),
])
def test_slotted_holes_let_the_key_through_where_they_should(layer, inside, outside):
    outline = layer_outline(layer, margin=0.0)
    for point in inside:
        assert inside_outline(outline, *point), (layer, point)
    for point in outside:
        assert not inside_outline(outline, *point), (layer, point)
    # The convex pieces tile the plate minus exactly that hole.
    pieces = outlined_plate_pieces(LAYER_SIZE_M, LAYER_THICKNESS_M, (0.01, -0.005), outline,
                                   margin=0.0)
    area = sum(polygon_area([v[:2] for v in piece[:len(piece) // 2]]) for piece in pieces)
    hole = polygon_area(ordered_outline(outline)[0])
    assert area == pytest.approx(LAYER_SIZE_M[0] * LAYER_SIZE_M[1] - hole, rel=1e-9)
    for piece in pieces:
        ring = np.array([v[:2] for v in piece[:len(piece) // 2]])
        edges = np.diff(np.vstack([ring, ring[:1]]), axis=0)
        cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        assert np.all(cross >= -1e-12) or np.all(cross <= 1e-12)
        for x, y in ring:       # no corner of a piece inside the hole
            assert not inside_outline(outline, x - 0.01, y + 0.005) or \
                min(math.hypot(x - 0.01 - a, y + 0.005 - b) for a, b in outline) < 1e-9


def test_tasks_are_drawn_from_the_seed_and_round_trip_through_json():
    assert maze_task(3) == maze_task(3)
    drawn = {maze_task(seed).configuration for seed in range(40)}
    assert len(drawn) > 20 and drawn <= set(all_configurations())
    task = maze_task(5, 'c, ss+, c, ds, ss-, c')
    assert task.configuration == 'C,SS+,C,DS,SS-,C'
    assert [round(d, 3) for d in task.layout.hole_diameters] == [0.074, 0.058, 0.074, 0.058,
                                                                 0.058, 0.074]
    data = json.loads(task.to_json())
    assert data['name'] == 'peg_in_maze' and data['solvable'] is True
    assert PegInMazeTask.from_json(task.to_json()) == task
    with pytest.raises(MazeError, match='not a peg-in-maze task'):
        PegInMazeTask.from_json('{"seed": 1}')


def test_given_hole_offsets_place_the_holes_and_bad_ones_are_refused():
    configuration = 'C,SS+,C,DS,SS-,C'
    offsets = [0.001 * k for k in range(12)]
    task = maze_task(7, configuration, offsets)
    assert task.layout.hole_offsets == tuple(zip(offsets[::2], offsets[1::2]))
    assert task.layout.layer_shifts == maze_task(7, configuration, [0.0] * 12).layout.layer_shifts
    assert PegInMazeTask.from_json(task.to_json()) == task
    with pytest.raises(TaskError, match='2 values'):
        maze_task(7, configuration, [0.0] * 11)
    # 42 mm along x: within the 42.5 mm a 58 mm circle may lie off centre, but its slot
    # (39.6 mm out from the circle's centre) leaves the 160 mm plate.
    past = [0.0] * 12
    past[2] = 0.042
    with pytest.raises(TaskError, match='layer 2: .*past the plate'):
        maze_task(7, configuration, past)
    with pytest.raises(ParamError, match='layer 2: .*past the plate'):
        FIXTURE.params.create(configuration=configuration, hole_offsets=tuple(past))
    with pytest.raises(ParamError, match='2 values'):
        FIXTURE.params.create(hole_offsets=(0.0, 0.0))


def test_every_drawn_slotted_hole_fits_its_plate_and_the_other_tasks_are_unchanged():
    """A slot reaches 39.6 mm from its centre, past the 29 mm circle the draw's bound is for.

    Seed 5001 drew an SS hole 41.6 mm off centre: its plate could not be cut (a crash at
    reset). Such holes are drawn again; a seed whose holes all fitted keeps its task.
    """
    kept = redrawn = 0
    for seed, configuration in itertools.product(range(5000, 5010),
                                                 all_configurations()[::3]):
        task = maze_task(seed, configuration)
        layers = parse_configuration(configuration)
        assert all(hole_fits_plate(LAYER_SIZE_M, offset, layer_outline(layer))
                   for offset, layer in zip(task.layout.hole_offsets, layers))
        diameters = [0.074 if layer.kind == 'C' else 0.058 for layer in layers]
        plain = layered_task(seed, stream='task/peg_in_maze/layout',
                             hole_diameters=diameters, draw='thesis')
        if all(hole_fits_plate(LAYER_SIZE_M, offset, layer_outline(layer))
               for offset, layer in zip(plain.hole_offsets, layers)):
            assert plain == task.layout
            kept += 1
        else:
            redrawn += 1
    assert kept > 0 and redrawn > 0          # both kinds of seed were tried


def test_the_keyed_passage_from_a_c_layer_has_the_room_worked_by_hand():
    """Into layer 2 (SS+) with the key in layer 1 (C), whose hole has no offset or turn."""
    layers = parse_configuration('C,SS+,C,DS,SS-,C')
    centre = np.array(CONTAINER_CENTRE_M)
    flat = (0.0, (0.0, 0.0))
    # Key along +x: the C hole within 2.5 mm toward the key, the peg within 3.5 mm of the
    # slotted hole's centre, the C layer sliding 15 mm: open up to 21 mm along x.
    assert keyed_passage_slack(layers, 2, 1, centre + (0.021, 0.0), flat) == \
        pytest.approx(0.0, abs=1e-9)
    assert keyed_passage_slack(layers, 2, 1, centre + (0.0215, 0.0), flat) == \
        pytest.approx(-0.0005)
    # The key the other way: the peg's body has 11.5 mm on that side, 9 mm to spare there.
    assert keyed_passage_slack(layers, 2, -1, centre + (0.021, 0.0), flat) == \
        pytest.approx(0.009)
    # Across: the play, the slot's 1.5 mm and the key's corners in the C circle.
    across = 0.015 + 0.0015 + math.sqrt(0.037 ** 2 - KEY_TIP_M ** 2) - 0.0065
    assert keyed_passage_slack(layers, 2, 1, centre + (0.0, across), flat) == \
        pytest.approx(0.0, abs=1e-9)
    # A layer turned 1 deg takes 1.47 mm of its play along x.
    yaw = math.radians(1.0)
    taken = 0.080 * (math.cos(yaw) - 1.0) + 0.085 * math.sin(yaw)
    assert keyed_passage_slack(layers, 2, 1, centre + (0.021, 0.0), (yaw, (0.0, 0.0))) == \
        pytest.approx(-taken)
    # Nothing above is C: the peg's body alone limits the way (the stack's reach check).
    assert keyed_passage_slack(layers, 3, 1, centre + (0.03, 0.03), flat) == math.inf
    assert keyed_passage_slack(layers, 1, 1, centre, flat) == math.inf


def test_the_draw_keeps_every_keyed_passage_open_and_the_other_tasks_unchanged():
    """Seeds 5022 and 7002 drew tasks whose keyed passage was shut; they are drawn again.

    7002 (C,C,SS+,DS,SS-,C): layer 2 against the container's wall, its hole 10.5 mm short
    of layer 3's, the key's tip at its rim under the 40 N pull; layer 3 took no key along
    +x, and the run failed "no hole on layer 3 with the key either way".
    """
    shut = [(5022, 'C,DS,SS-,SS+,C,C'), (7002, 'C,C,SS+,DS,SS-,C')]
    pairs = shut + list(itertools.product(range(5000, 5004), all_configurations()[::6]))
    kept, redrawn = 0, []
    for seed, configuration in pairs:
        task = maze_task(seed, configuration)
        assert keyed_slack(task) >= 0.0
        layers = parse_configuration(configuration)

        def fits(i, offset, layers=layers):
            return hole_fits_plate(LAYER_SIZE_M, offset, layer_outline(layers[i - 1]))
        diameters = [0.074 if layer.kind == 'C' else 0.058 for layer in layers]
        plain = layered_task(seed, stream='task/peg_in_maze/layout', hole_diameters=diameters,
                             draw='thesis', hole_fits=fits)
        if keyed_slack(PegInMazeTask(seed, configuration, plain)) >= 0.0:
            assert plain == task.layout
            kept += 1
        else:
            redrawn.append((seed, configuration))
    assert kept > 0 and set(shut) <= set(redrawn)


def drop(make_world_with, model, layer: Layer, key_deg: float) -> float:
    """Let the keyed peg fall (zero effort) onto a one-layer stack over the layer's hole;
    return how far below the layer's top its tip came to rest (m)."""
    diameter = 0.074 if layer.kind == 'C' else 0.058
    task = peg_in_hole_task(4, layers=1, hole_diameters=[diameter])
    world = make_world_with(KEYED_PEG)
    world.set_breakaway_limits(0.0, 0.0)      # a free fall's landing is not what is tested
    build_stack(world, task, lambda i: outlined_plate_pieces(
        LAYER_SIZE_M, LAYER_THICKNESS_M, task.hole_offsets[0], layer_outline(layer)))
    hole = task.hole_position(1)
    top = task.layer_top_z(1)
    world.reset(model.inverse_kinematics(np.array(
        [hole[0], hole[1], top + 0.004, task.layer_yaws[0] + math.radians(key_deg)])))
    for _ in range(700):
        world.step(np.zeros(4))
    return top - model.forward_kinematics(world.arm_state().position)[2]


@pytest.fixture
def make_world_with(urdf_path, plant):
    from adept_sim.world import AdeptWorld
    worlds = []

    def factory(part):
        world = AdeptWorld(urdf_path, plant, part=part)
        worlds.append(world)
        return world
    yield factory
    for world in worlds:
        world.close()


@pytest.mark.parametrize('layer, passes, blocked', [
    (Layer('C'), (0, 90, 180), ()),
    (Layer('SS', 1), (0, 2), (8, 90, 180)),
    (Layer('SS', -1), (180,), (0, 90)),
    (Layer('DS'), (0, 25, 180), (90, 60)),
])
def test_the_key_passes_a_layer_only_where_its_hole_lets_it(make_world_with, model, layer,
                                                            passes, blocked):
    trials = itertools.chain(((d, True) for d in passes), ((d, False) for d in blocked))
    for key_deg, through in trials:
        depth = drop(make_world_with, model, layer, key_deg)
        if through:         # down to the container's floor, one layer thickness below
            assert depth == pytest.approx(LAYER_THICKNESS_M, abs=1e-3), (layer, key_deg)
        else:               # the key rests on the layer
            assert abs(depth) < 1e-3, (layer, key_deg, depth)
