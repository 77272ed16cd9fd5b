"""An operator's hand on the tool, as in the thesis' motor characterization (3.1).

The hand holds the TCP rigidly (AdeptWorld.hold_by_hand) and moves it quasi-statically along
a joint-space path: a reference that ramps from where the robot was grabbed toward a joint
target at a speed per joint, turned into the TCP pose by the robot's kinematics. Whatever the
motors push, the hand takes through the sensor: what the JR3 reads is the robot's effort.
"""

import math

import numpy as np

from adept_common.robot import RobotModel


class HandError(ValueError):
    """A hand target that cannot be followed."""


class Hand:
    """The hand's joint-space reference and the pose it holds the TCP at, step by step."""

    def __init__(self, world, model: RobotModel) -> None:
        self.world = world
        self.model = model
        self.reference = None
        self.target = None
        self.speed = np.zeros(4)
        self._hook = None

    @property
    def holding(self) -> bool:
        """Whether the hand holds the tool."""
        return self.world.hand is not None

    def grab(self) -> None:
        """Hold the tool where it is; the reference starts at the robot's joints."""
        if self.holding:
            return
        self.world.hold_by_hand()
        self.reference = self.world.arm_state().position.copy()
        self.target = self.reference.copy()
        if self._hook is None:
            self._hook = self._before_step
            self.world.add_step_hook(self._hook)

    def release(self) -> None:
        """Let go."""
        self.world.release_hand()
        if self._hook is not None:
            self.world.remove_step_hook(self._hook)
            self._hook = None

    def set_target(self, q_target, speed) -> None:
        """Move the held tool toward joint positions q_target at these joint speeds."""
        q_target = np.asarray(q_target, dtype=float)
        speed = np.asarray(speed, dtype=float)
        if q_target.shape != (4,) or speed.shape != (4,) or not (
                np.all(np.isfinite(q_target)) and np.all(np.isfinite(speed))):
            raise HandError('a hand target needs four finite positions and four speeds')
        if np.any(speed < 0.0):
            raise HandError('hand speeds must not be negative')
        if not self.model.within_limits(q_target):
            raise HandError(f'hand target {np.round(q_target, 4).tolist()} outside the '
                            'joint limits')
        if not self.holding:
            raise HandError('the hand does not hold the tool')
        self.target, self.speed = q_target, speed

    def _before_step(self) -> None:
        if not self.holding or self.reference is None:
            return
        dt = self.world.dt_s / self.world.substeps
        self.reference = self.reference + np.clip(self.target - self.reference,
                                                  -self.speed * dt, self.speed * dt)
        pose = self.model.forward_kinematics(self.reference)
        half = 0.5 * pose[3]
        self.world.move_hand(pose[:3], np.array([0.0, 0.0, math.sin(half), math.cos(half)]))
