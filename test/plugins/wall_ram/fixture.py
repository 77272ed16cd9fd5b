"""The ram's fixture: a floor plate under the tool point and a wall beside it (test plug-in)."""

from dataclasses import dataclass
import json

from adept_common.params import ParamSet
from adept_sim.fixtures import box_shape, FixtureSpec, GROUP_PART, GROUP_STATIC, static_box
from adept_sim.parts import PEG

HOME_TOOL_M = (0.425, 0.375, 0.21)        # the tool point at the home pose
FLOOR_HALF_M = (0.1, 0.1, 0.01)
FLOOR_DEPTH_M = 0.01                      # floor top below the home tool point
WALL_HALF_M = (0.01, 0.1, 0.04)
WALL_GAP_M = 0.02                         # from the peg's side (radius 25.5 mm) to the wall


@dataclass(frozen=True)
class RamParams(ParamSet):
    """No variants."""


@dataclass(frozen=True)
class RamTask:
    """Where the floor and the wall are (nothing drawn: the test is deterministic)."""

    seed: int
    name: str = 'wall_ram'

    @property
    def floor_top_z(self) -> float:
        """Height of the floor's top."""
        return HOME_TOOL_M[2] - FLOOR_DEPTH_M

    @property
    def wall_x(self) -> float:
        """x of the wall's face toward the part."""
        return HOME_TOOL_M[0] + 0.0255 + WALL_GAP_M

    def to_json(self) -> str:
        """Return the task as JSON."""
        return json.dumps({'name': self.name, 'seed': self.seed})

    def describe(self) -> str:
        """Where the wall is, for logs."""
        return f'wall face at x {self.wall_x:.3f} m'

    @classmethod
    def from_json(cls, text: str) -> 'RamTask':
        """Parse to_json's output."""
        return cls(seed=int(json.loads(text)['seed']))


@dataclass
class RamFixture:
    """Floor and wall in the world."""

    task: RamTask
    bodies: tuple

    def remove(self, client: int) -> None:
        """Take them out."""
        import pybullet as pb
        for body in self.bodies:
            pb.removeBody(body, physicsClientId=client)

    def shapes(self, client: int) -> list:
        """Two boxes."""
        return [box_shape(client, 'ram', k, body, (0.5, 0.5, 0.55, 1.0))
                for k, body in enumerate(self.bodies)]

    def show(self, client: int, poses: dict) -> None:
        """Nothing moves."""


def make_task(seed: int, params: RamParams) -> RamTask:
    """Return the task of a seed."""
    return RamTask(seed=seed)


def build(world, task: RamTask) -> RamFixture:
    """Add the floor and the wall."""
    floor = static_box(world.client, FLOOR_HALF_M,
                       (HOME_TOOL_M[0], HOME_TOOL_M[1], task.floor_top_z - FLOOR_HALF_M[2]),
                       friction=0.3)
    wall = static_box(world.client, WALL_HALF_M,
                      (task.wall_x + WALL_HALF_M[0], HOME_TOOL_M[1],
                       task.floor_top_z + WALL_HALF_M[2]), friction=0.3)
    world.set_part_collision(GROUP_PART, GROUP_STATIC)
    return RamFixture(task, (floor, wall))


FIXTURE = FixtureSpec(name='wall_ram', params=RamParams, make_task=make_task,
                      task_from_json=RamTask.from_json, build=build, part=PEG)
