"""The scene as simple shapes (for /scene/markers and renders): robot links and the fixture.

Pure PyBullet queries: every box and cylinder visual of the robot at its link pose, the
released part, and what the fixture reports of itself (Fixture.shapes).
"""

from dataclasses import dataclass

import pybullet as pb

from adept_sim.parts import Box

GEOM_BOX, GEOM_CYLINDER = 3, 4
PART_RGBA = (0.85, 0.55, 0.2, 1.0)
ROBOT_RGBA = (0.75, 0.75, 0.78, 1.0)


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


def compose(position, orientation, local_position, local_orientation) -> tuple:
    """Pose of a local frame given in a frame: (position, xyzw quaternion)."""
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
        if link == world.part_link and not world.grasped:
            continue
        position, orientation = compose(frame[0], frame[1], visual[5], visual[6])
        if geometry == GEOM_BOX:
            kind, scale = 'cube', tuple(dims)
        else:
            kind, scale = 'cylinder', (2 * dims[1], 2 * dims[1], dims[0])
        rgba = PART_RGBA if link == world.part_link else ROBOT_RGBA
        shapes.append(Shape('robot', index, kind, tuple(position), tuple(orientation), scale,
                            rgba))
    if world.free_part is not None:
        position, orientation = world.free_part_pose()
        shapes += part_shapes_at(world.part, position, orientation)
    return shapes


def part_shapes_at(part, position, orientation, *, ns: str = 'part') -> list:
    """Return the shapes of a part whose part frame is at (position, orientation)."""
    shapes = []
    for i, shape in enumerate(part.shapes):
        if isinstance(shape, Box):
            local = pb.getQuaternionFromEuler((0.0, 0.0, shape.yaw))
            kind, scale = 'cube', tuple(2 * v for v in shape.half_extents)
        else:
            local = (0.0, 0.0, 0.0, 1.0)
            kind, scale = 'cylinder', (2 * shape.radius, 2 * shape.radius, shape.length)
        centre, turn = compose(position, orientation, shape.position, local)
        shapes.append(Shape(ns, i, kind, tuple(centre), tuple(turn), scale, part.rgba))
    return shapes
