"""The toy assembly's fixture: a rigid plate under the tool point (a test plug-in)."""

from dataclasses import dataclass
import json

from adept_common.params import param, ParamSet
from adept_sim.fixtures import (box_shape, FixtureError, FixtureSpec, GROUP_PART,
                                GROUP_STATIC, static_box)
from adept_sim.parts import PEG

HOME_TOOL_M = (0.425, 0.375, 0.21)        # the tool point at the home pose
HALF_M = (0.05, 0.05, 0.01)


@dataclass(frozen=True)
class PlateParams(ParamSet):
    """The fixture's variant: how far below the tool point the plate's top is."""

    depth_m: float = param(0.01, 'plate top below the home tool point (m)', low=0.002,
                           high=0.05)


@dataclass(frozen=True)
class PlateTask:
    """Where the plate is (its seed draws nothing: the toy is deterministic)."""

    seed: int
    top_z: float
    name: str = 'press_release'

    def to_json(self) -> str:
        """Return the task as JSON."""
        return json.dumps({'name': self.name, 'seed': self.seed, 'top_z': self.top_z})

    def describe(self) -> str:
        """Return the plate height for logs."""
        return f'plate top at {self.top_z:.3f} m'

    @classmethod
    def from_json(cls, text: str) -> 'PlateTask':
        """Parse to_json's output."""
        data = json.loads(text)
        return cls(seed=int(data['seed']), top_z=float(data['top_z']))


@dataclass
class PlateFixture:
    """The plate in the world."""

    task: PlateTask
    body: int

    def remove(self, client: int) -> None:
        """Take the plate out."""
        import pybullet as pb
        pb.removeBody(self.body, physicsClientId=client)

    def shapes(self, client: int) -> list:
        """Return the plate as one box."""
        return [box_shape(client, 'plate', 0, self.body, (0.5, 0.5, 0.55, 1.0))]

    def show(self, client: int, poses: dict) -> None:
        """Place nothing: the plate does not move."""


# A seed whose task cannot be drawn: campaigns must record such a trial as an error.
BROKEN_SEED = 999


def make_task(seed: int, params: PlateParams) -> PlateTask:
    """Return the task of a seed."""
    if seed == BROKEN_SEED:
        raise FixtureError(f'seed {seed} has no plate (a failing trial, for the tests)')
    return PlateTask(seed=seed, top_z=HOME_TOOL_M[2] - params.depth_m)


def build(world, task: PlateTask) -> PlateFixture:
    """Add the plate; the part meets it."""
    body = static_box(world.client, HALF_M,
                      (HOME_TOOL_M[0], HOME_TOOL_M[1], task.top_z - HALF_M[2]), friction=0.5)
    world.set_part_collision(GROUP_PART, GROUP_STATIC)
    return PlateFixture(task, body)


FIXTURE = FixtureSpec(name='press_release', params=PlateParams, make_task=make_task,
                      task_from_json=PlateTask.from_json, build=build, part=PEG)
