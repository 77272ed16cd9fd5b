"""The scene as simple shapes (for /scene/markers and renders): robot links and the fixture.

Pure PyBullet queries: every box and cylinder visual of the robot at its link pose, the
container's boxes, each layer as a translucent box with its hole as a dark cylinder.
"""

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from adept_sim.tasks import LAYER_SIZE_M, LAYER_THICKNESS_M, rotation

GEOM_BOX, GEOM_CYLINDER = 3, 4


@dataclass(frozen=True)
class Shape:
    """One shape: namespace and id, 'cube' or 'cylinder', pose, full size, colour."""

    ns: str
    id: int
    kind: str
    position: tuple
    orientation: tuple          # xyzw
    scale: tuple                # x, y, z (cylinder: diameter, diameter, length)
    rgba: tuple


def _compose(position, orientation, local_position, local_orientation) -> tuple:
    return pb.multiplyTransforms(position, orientation, local_position, local_orientation)


def robot_shapes(world) -> list:
    """Box and cylinder visuals of the robot's links at their current poses."""
    c = world.client
    shapes = []
    for index, visual in enumerate(pb.getVisualShapeData(world.robot, physicsClientId=c)):
        link, geometry, dims = visual[1], visual[2], visual[3]
        if geometry not in (GEOM_BOX, GEOM_CYLINDER):
            continue
        if link == -1:
            frame = pb.getBasePositionAndOrientation(world.robot, physicsClientId=c)
        else:
            state = pb.getLinkState(world.robot, link, computeForwardKinematics=1,
                                    physicsClientId=c)
            frame = (state[4], state[5])
        position, orientation = _compose(frame[0], frame[1], visual[5], visual[6])
        if geometry == GEOM_BOX:
            kind, scale = 'cube', tuple(dims)
        else:
            kind, scale = 'cylinder', (2 * dims[1], 2 * dims[1], dims[0])
        part = link == world.part_link
        rgba = (0.85, 0.55, 0.2, 1.0) if part else (0.75, 0.75, 0.78, 1.0)
        shapes.append(Shape('robot', index, kind, tuple(position), tuple(orientation), scale,
                            rgba))
    if world.free_part is not None:
        position, orientation = world.free_part_pose()
        radius, length, offset = world._part_cylinder
        centre, _ = _compose(position, orientation, offset, (0, 0, 0, 1))
        shapes.append(Shape('part', 0, 'cylinder', tuple(centre), tuple(orientation),
                            (2 * radius, 2 * radius, length), (0.85, 0.55, 0.2, 1.0)))
    return shapes


def fixture_shapes(world, fixture) -> list:
    """Return the container's boxes, each layer and its hole."""
    if fixture is None:
        return []
    c = world.client
    shapes = []
    for index, body in enumerate(fixture.container):
        visual = pb.getVisualShapeData(body, physicsClientId=c)[0]
        position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        shapes.append(Shape('container', index, 'cube', tuple(position), tuple(orientation),
                            tuple(visual[3]), (0.45, 0.45, 0.5, 1.0)))
    task = fixture.task
    for i, (x, y, z, yaw) in enumerate(fixture.layer_poses(c), start=1):
        orientation = tuple(pb.getQuaternionFromEuler((0.0, 0.0, yaw)))
        shapes.append(Shape('layer', i, 'cube', (x, y, z), orientation,
                            (LAYER_SIZE_M[0], LAYER_SIZE_M[1], LAYER_THICKNESS_M),
                            (0.55, 0.75, 0.95, 0.45)))
        hole = np.array([x, y]) + rotation(yaw) @ np.array(task.hole_offsets[i - 1])
        diameter = task.hole_diameters[i - 1]
        shapes.append(Shape('hole', i, 'cylinder', (float(hole[0]), float(hole[1]), z),
                            orientation, (diameter, diameter, LAYER_THICKNESS_M + 5e-4),
                            (0.1, 0.15, 0.25, 0.9)))
    return shapes
