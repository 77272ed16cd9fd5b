"""Assembly fixtures in the PyBullet world: the multi-tier peg-in-hole container (thesis 5.1).

A holed layer is one dynamic multibody: its base is the holed plate as a compound of exact
convex pieces (wedges around the hole, from one OBJ with one object per piece), which only the
peg touches; a fixed child link is a plain box proxy, which only the other layers and the
container touch (DESIGN.md "Physics": cheap stacking, exact hole). Bullet grows hulls by the
collision margin, so the pieces are shrunk by it.
"""

from dataclasses import dataclass
import math
from pathlib import Path
import tempfile

import numpy as np
import pybullet as pb

from adept_sim.tasks import (CONTAINER_INNER_M, LAYER_SIZE_M, LAYER_THICKNESS_M,
                             PegInHoleTask, rotation, WALL_HEIGHT_ABOVE_STACK_M)

# Collision groups (bits). Robot links keep Bullet's default group 1, which none of these
# masks contain, so only the peg meets the fixture.
GROUP_PEG = 4
GROUP_CONTAINER = 8
GROUP_PROXY = 32
GROUP_HOLED = 64
PEG_COLLISION = (GROUP_PEG, GROUP_HOLED | GROUP_CONTAINER)
PLATE_MARGIN_M = 2e-4
HOLE_PIECES = 40
WALL_THICKNESS_M = 0.010
BASE_THICKNESS_M = 0.020
# Plexiglass-like: Bullet multiplies the two bodies' coefficients (0.6 x 0.6 = 0.36).
LAYER_FRICTION = 0.6
CONTAINER_FRICTION = 0.6
PEG_FRICTION = 0.6
PLEXIGLASS_DENSITY = 1190.0


def holed_plate_pieces(size, thickness, hole_centre, hole_radius, *, pieces=HOLE_PIECES,
                       margin=PLATE_MARGIN_M) -> list:
    """Convex prisms that tile a size[0] x size[1] plate minus a circular hole.

    Each piece is the plate intersected with a wedge from the hole centre and with the outer
    side of the chord between the wedge's rays; the polygon's inscribed circle is the hole.
    Every face is moved inward by `margin` (Bullet adds it back). Returns lists of (x, y, z).
    """
    hx, hy = size[0] / 2 - margin, size[1] / 2 - margin
    z = thickness / 2 - margin
    cx, cy = hole_centre
    radius = (hole_radius + margin) / math.cos(math.pi / pieces)
    if abs(cx) + radius >= hx or abs(cy) + radius >= hy:
        raise ValueError('the hole does not fit inside the plate')
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]

    def ray_hit(angle):
        dx, dy = math.cos(angle), math.sin(angle)
        t = min(((hx if dx > 0 else -hx) - cx) / dx if abs(dx) > 1e-12 else math.inf,
                ((hy if dy > 0 else -hy) - cy) / dy if abs(dy) > 1e-12 else math.inf)
        return (cx + t * dx, cy + t * dy)

    result = []
    step = 2 * math.pi / pieces
    for k in range(pieces):
        a, b = k * step, (k + 1) * step
        polygon = [(cx + radius * math.cos(a), cy + radius * math.sin(a)), ray_hit(a)]
        inside = []
        for x, y in corners:
            angle = math.atan2(y - cy, x - cx) % (2 * math.pi)
            if a < angle < b:
                inside.append((angle, (x, y)))
        polygon += [point for _, point in sorted(inside)]
        polygon += [ray_hit(b), (cx + radius * math.cos(b), cy + radius * math.sin(b))]
        result.append([(x, y, s * z) for s in (-1, 1) for x, y in polygon])
    return result


def write_obj(pieces: list, path: Path) -> None:
    """One OBJ object per convex piece (prisms: bottom ring then top ring of vertices)."""
    lines, base = [], 1
    for i, vertices in enumerate(pieces):
        n = len(vertices) // 2
        lines.append(f'o piece{i}')
        lines += [f'v {x:.7f} {y:.7f} {z:.7f}' for x, y, z in vertices]
        lines.append('f ' + ' '.join(str(base + j) for j in reversed(range(n))))
        lines.append('f ' + ' '.join(str(base + n + j) for j in range(n)))
        for j in range(n):
            k = (j + 1) % n
            lines.append(f'f {base + j} {base + k} {base + n + k} {base + n + j}')
        base += 2 * n
    path.write_text('\n'.join(lines) + '\n')


@dataclass
class PegInHoleFixture:
    """Bodies of a built peg-in-hole fixture."""

    task: PegInHoleTask
    container: list
    layers: list

    def remove(self, client: int) -> None:
        """Take every body of the fixture out of the world."""
        for body in self.container + self.layers:
            pb.removeBody(body, physicsClientId=client)
        self.container, self.layers = [], []

    def layer_poses(self, client: int) -> list:
        """(x, y, z, yaw) of every layer's centre."""
        poses = []
        for body in self.layers:
            position, orientation = pb.getBasePositionAndOrientation(body,
                                                                     physicsClientId=client)
            yaw = pb.getEulerFromQuaternion(orientation)[2]
            poses.append((position[0], position[1], position[2], yaw))
        return poses


def _static_box(client, half, position, rgba=(0.6, 0.6, 0.65, 1.0)) -> int:
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba,
                                  physicsClientId=client)
    body = pb.createMultiBody(0.0, shape, visual, basePosition=position,
                              physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=CONTAINER_FRICTION, frictionAnchor=1,
                      physicsClientId=client)
    pb.setCollisionFilterGroupMask(body, -1, GROUP_CONTAINER, GROUP_PROXY | GROUP_PEG,
                                   physicsClientId=client)
    return body


def build_peg_in_hole(world, task: PegInHoleTask) -> PegInHoleFixture:
    """Add the container and the holed layers of `task` to an AdeptWorld."""
    c = world.client
    cx, cy = task.container_centre
    inner_x, inner_y = CONTAINER_INNER_M
    stack = task.layers * LAYER_THICKNESS_M
    wall_h = stack + WALL_HEIGHT_ABOVE_STACK_M
    w = WALL_THICKNESS_M
    container = [_static_box(c, (inner_x / 2 + w, inner_y / 2 + w, BASE_THICKNESS_M / 2),
                             (cx, cy, task.floor_z - BASE_THICKNESS_M / 2))]
    for sx in (-1, 1):
        container.append(_static_box(c, (w / 2, inner_y / 2 + w, wall_h / 2),
                                     (cx + sx * (inner_x / 2 + w / 2), cy,
                                      task.floor_z + wall_h / 2)))
    for sy in (-1, 1):
        container.append(_static_box(c, (inner_x / 2, w / 2, wall_h / 2),
                                     (cx, cy + sy * (inner_y / 2 + w / 2),
                                      task.floor_z + wall_h / 2)))
    layers = []
    with tempfile.TemporaryDirectory(prefix='fga_fixture_') as tmp:
        for i in range(1, task.layers + 1):
            layers.append(_layer(world, task, i, Path(tmp) / f'layer{i}.obj'))
    world.set_part_collision(*PEG_COLLISION, lateral_friction=PEG_FRICTION)
    return PegInHoleFixture(task, container, layers)


def _layer(world, task: PegInHoleTask, i: int, obj: Path) -> int:
    c = world.client
    offset = task.hole_offsets[i - 1]
    radius = task.hole_diameters[i - 1] / 2
    write_obj(holed_plate_pieces(LAYER_SIZE_M, LAYER_THICKNESS_M, offset, radius), obj)
    holed = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(obj), physicsClientId=c)
    visual = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj),
                                  rgbaColor=(0.55, 0.75, 0.95, 0.6), physicsClientId=c)
    half = (LAYER_SIZE_M[0] / 2, LAYER_SIZE_M[1] / 2, LAYER_THICKNESS_M / 2)
    proxy = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
    area = LAYER_SIZE_M[0] * LAYER_SIZE_M[1] - math.pi * radius ** 2
    mass = PLEXIGLASS_DENSITY * area * LAYER_THICKNESS_M
    centre = task.layer_centre(i)
    z = task.layer_top_z(i) - LAYER_THICKNESS_M / 2
    yaw = task.layer_yaws[i - 1]
    inertia = [mass / 12 * (LAYER_SIZE_M[1] ** 2 + LAYER_THICKNESS_M ** 2),
               mass / 12 * (LAYER_SIZE_M[0] ** 2 + LAYER_THICKNESS_M ** 2),
               mass / 12 * (LAYER_SIZE_M[0] ** 2 + LAYER_SIZE_M[1] ** 2)]
    body = pb.createMultiBody(
        baseMass=mass, baseCollisionShapeIndex=holed, baseVisualShapeIndex=visual,
        basePosition=[centre[0], centre[1], z],
        baseOrientation=pb.getQuaternionFromEuler([0.0, 0.0, yaw]),
        linkMasses=[1e-3], linkCollisionShapeIndices=[proxy], linkVisualShapeIndices=[-1],
        linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]],
        linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
        linkParentIndices=[0], linkJointTypes=[pb.JOINT_FIXED], linkJointAxis=[[0, 0, 1]],
        physicsClientId=c)
    pb.changeDynamics(body, -1, localInertiaDiagonal=inertia, collisionMargin=PLATE_MARGIN_M,
                      lateralFriction=LAYER_FRICTION, frictionAnchor=1, physicsClientId=c)
    pb.changeDynamics(body, 0, lateralFriction=LAYER_FRICTION, frictionAnchor=1,
                      physicsClientId=c)
    pb.setCollisionFilterGroupMask(body, -1, GROUP_HOLED, GROUP_PEG, physicsClientId=c)
    pb.setCollisionFilterGroupMask(body, 0, GROUP_PROXY, GROUP_PROXY | GROUP_CONTAINER,
                                   physicsClientId=c)
    return body


def hole_positions(fixture: PegInHoleFixture, client: int) -> list:
    """Return the current xy of every layer's hole centre (layers slide and turn)."""
    result = []
    for (x, y, _, yaw), offset in zip(fixture.layer_poses(client), fixture.task.hole_offsets):
        result.append(np.array([x, y]) + rotation(yaw) @ np.array(offset))
    return result
