"""Parts the gripper holds: geometry, mass and grasp frame of each, for grasp and release.

A part is described in the gripper's part frame (the URDF link `part`, at the fingers):
every part reaches from z = 0 down to the tool point at z = -TOOL_LENGTH_M, where the URDF's
`tcp` frame is, so the attractor and the supervisor's poses always refer to the part's tip.
The world writes the part into the robot's URDF (inertial, visuals, collisions) when it
loads the robot, and builds the same shapes as a free body when the gripper opens.
"""

from dataclasses import dataclass
import math
import re
from typing import Union

TOOL_LENGTH_M = 0.1          # the URDF's tcp_joint: part frame to tool point


class PartError(ValueError):
    """A part that cannot be built (bad geometry, mass or inertia)."""


@dataclass(frozen=True)
class Box:
    """A box of half extents (m) at a position of the part frame, turned by yaw (rad)."""

    half_extents: tuple
    position: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along z of radius and length (m) centred at a position of the part frame."""

    radius: float
    length: float
    position: tuple = (0.0, 0.0, 0.0)


Shape = Union[Box, Cylinder]


@dataclass(frozen=True)
class Part:
    """A graspable part: collision and visual shapes, mass, centre of mass, inertia, friction.

    inertia_kgm2: (ixx, iyy, izz) about the centre of mass, axes of the part frame.
    """

    name: str
    shapes: tuple
    mass_kg: float
    com_m: tuple
    inertia_kgm2: tuple
    friction: float = 0.6
    rgba: tuple = (0.85, 0.55, 0.2, 1.0)

    def __post_init__(self) -> None:
        if not self.shapes:
            raise PartError(f'part {self.name} has no shapes')
        if not (self.mass_kg > 0 and all(v > 0 for v in self.inertia_kgm2)):
            raise PartError(f'part {self.name} needs a positive mass and inertia')
        low = self.bottom_m()
        if low < -TOOL_LENGTH_M - 1e-9:
            raise PartError(f'part {self.name} reaches below the tool point '
                            f'({low:.4f} m < {-TOOL_LENGTH_M} m)')

    def bottom_m(self) -> float:
        """Lowest z of any shape in the part frame (negative: below the frame)."""
        return min(shape.position[2] - (shape.half_extents[2] if isinstance(shape, Box)
                                        else shape.length / 2) for shape in self.shapes)

    def radius_m(self) -> float:
        """Largest distance of any shape from the part axis (for the gripper's clearance)."""
        reach = 0.0
        for shape in self.shapes:
            x, y, _ = shape.position
            if isinstance(shape, Box):
                hx, hy, _ = shape.half_extents
                reach = max(reach, math.hypot(x, y) + math.hypot(hx, hy))
            else:
                reach = max(reach, math.hypot(x, y) + shape.radius)
        return reach


def cylinder_inertia(mass_kg: float, radius_m: float, length_m: float) -> tuple:
    """(ixx, iyy, izz) of a solid cylinder along z about its centre."""
    side = mass_kg * (3 * radius_m ** 2 + length_m ** 2) / 12
    return (side, side, mass_kg * radius_m ** 2 / 2)


# The peg of the multi-tier peg-in-hole (thesis 5.1): 51 mm across, 100 mm long, 0.3 kg.
PEG = Part('peg', shapes=(Cylinder(0.0255, 0.1, (0.0, 0.0, -0.05)),), mass_kg=0.3,
           com_m=(0.0, 0.0, -0.05), inertia_kgm2=(3.0e-4, 3.0e-4, 9.75e-5))


def _origin(shape: Shape) -> str:
    x, y, z = shape.position
    yaw = shape.yaw if isinstance(shape, Box) else 0.0
    return f'<origin xyz="{x:.7f} {y:.7f} {z:.7f}" rpy="0 0 {yaw:.9f}"/>'


def _geometry(shape: Shape) -> str:
    if isinstance(shape, Box):
        sx, sy, sz = (2 * v for v in shape.half_extents)
        return f'<geometry><box size="{sx:.7f} {sy:.7f} {sz:.7f}"/></geometry>'
    return (f'<geometry><cylinder radius="{shape.radius:.7f}" length="{shape.length:.7f}"/>'
            '</geometry>')


def part_link_xml(part: Part) -> str:
    """Return the URDF <link name="part"> element of a part."""
    ixx, iyy, izz = part.inertia_kgm2
    cx, cy, cz = part.com_m
    r, g, b, a = part.rgba
    lines = ['<link name="part">',
             f'<inertial><origin xyz="{cx:.7f} {cy:.7f} {cz:.7f}"/>'
             f'<mass value="{part.mass_kg:.7f}"/>'
             f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/>'
             '</inertial>']
    for shape in part.shapes:
        lines.append(f'<visual>{_origin(shape)}{_geometry(shape)}'
                     f'<material name="part_{part.name}"><color rgba="{r} {g} {b} {a}"/>'
                     '</material></visual>')
        lines.append(f'<collision>{_origin(shape)}{_geometry(shape)}</collision>')
    lines.append('</link>')
    return '\n'.join(lines)


def urdf_with_part(urdf_xml: str, part: Part) -> str:
    """Return the robot description with its `part` link replaced by this part."""
    pattern = re.compile(r'<link name="part">.*?</link>', re.S)
    if len(pattern.findall(urdf_xml)) != 1:
        raise PartError('the URDF must have exactly one <link name="part">')
    return pattern.sub(lambda _: part_link_xml(part), urdf_xml)
