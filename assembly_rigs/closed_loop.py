"""Closed loop without ROS: world, JR3 chain and the controller cycle, stepped together.

For tests, claims, benchmarks and offline trials: the same cores the nodes run (the world,
adept_sim.ft_processing, adept_nac.cycle.ControllerCycle), without messaging.
"""

from dataclasses import dataclass, field

import numpy as np
import yaml

from adept_common.frames import SENSOR_FRAME
from adept_common.resources import share_file
from adept_common.robot import RobotModel
from adept_common.seeding import check_seed
from adept_common.timebase import seconds_to_ns
from adept_nac.admittance import AdmittanceGains, ForceOverride
from adept_nac.control import default_pd_gains, IdentifiedParams
from adept_nac.cycle import ControllerCycle
from adept_sim.ft_processing import FtConfig, FtProcessor, rotation_z, wrench_to_base
from adept_sim.parts import PEG
from adept_sim.plant import load_plant
from adept_sim.world import AdeptWorld

TARE_STEPS = 200


def board_config(*, noise: bool) -> FtConfig:
    """Return the ft_sensor node's chain (config/ft_sensor.yaml), optionally noise-free."""
    params = yaml.safe_load(share_file('config/ft_sensor.yaml').read_text())
    matrix = np.array(params['ft_sensor']['ros__parameters']['decoupling_matrix'])
    noise_std = np.array([0.3, 0.3, 0.3, 0.01, 0.01, 0.01]) if noise else np.zeros(6)
    return FtConfig(decoupling=matrix.reshape(6, 6), noise_std=noise_std, cutoff_hz=60.0,
                    dt_s=1e-3, saturation_force_n=85.0, tare_samples=50)


@dataclass
class Record:
    """Per-step samples of a run (task poses of robot and model, sensed and virtual wrench)."""

    t: list = field(default_factory=list)
    robot: list = field(default_factory=list)
    model: list = field(default_factory=list)
    f_env: list = field(default_factory=list)
    f_vir: list = field(default_factory=list)

    def arrays(self) -> dict:
        """Everything as numpy arrays."""
        return {k: np.array(v) for k, v in self.__dict__.items()}


class ClosedLoop:
    """A world and a ControllerCycle stepped in one loop at 1 kHz.

    The sensor is tared during TARE_STEPS braked steps before the loop is handed over, as
    ft_sensor tares at start-up; scene(world) adds fixtures before it, so they settle.
    """

    def __init__(self, *, mode: str, gains: AdmittanceGains, q0, seed: int = 0,
                 noise: bool = False, scene=None, part=PEG, identified_file=None) -> None:
        urdf = share_file('urdf/adept_one.urdf')
        self.world = AdeptWorld(urdf, load_plant(share_file('config/plant.yaml')), part=part)
        self.world.reset(np.asarray(q0, float))
        self.scene = scene(self.world) if scene is not None else None
        self.model = RobotModel.from_file(urdf)
        self.ident = IdentifiedParams.load(identified_file or
                                           share_file('config/identified.yaml'))
        self.cycle = ControllerCycle(self.model, self.ident, pd_gains=default_pd_gains(),
                                     admittance_gains=gains, dt_s=1e-3, mode=mode)
        self.sensor = FtProcessor(board_config(noise=noise), seed=check_seed(seed))
        self.sensor_yaw0 = self.model.flange_frame_yaw_offset(SENSOR_FRAME)
        self.world.set_brake(True)
        for _ in range(TARE_STEPS):
            self.world.step(np.zeros(4))
            self.sensor.process(self.world.raw_sensor())
        self.sensor.tare()
        self.world.set_brake(False)
        self.f_env = np.zeros(4)
        self.wrench = np.zeros(6)
        self.last = None

    @property
    def controller(self):
        """Return the admittance controller of the cycle: model state, cartesian inertia."""
        return self.cycle.admittance

    @property
    def now_ns(self) -> int:
        """Sim time of the current step (ns)."""
        return seconds_to_ns(self.world.time_s)

    def close(self) -> None:
        """Release the PyBullet client."""
        self.world.close()

    def sense(self) -> tuple:
        """Read the joints and the sensor chain for this step: (q, qd, f_env)."""
        state = self.world.arm_state()
        q = state.position
        wrench = wrench_to_base(self.sensor.process(self.world.raw_sensor()),
                                rotation_z(q[0] + q[1] + q[3] + self.sensor_yaw0))
        self.wrench = wrench
        self.f_env = wrench[[0, 1, 2, 5]]
        return q, state.velocity, self.f_env

    def cycle_step(self):
        """One cycle on the commands queued in the cycle: sense, control, actuate."""
        q, qd, f_env = self.sense()
        out = self.cycle.step(self.now_ns, q, qd, f_env)
        self.world.step(out.command)
        self.last = out
        return out

    def step(self, p_attr, v_attr=np.zeros(4), override: ForceOverride = None):
        """One cycle with this attractor in effect at once; returns the CycleOutput."""
        now = self.now_ns
        self.cycle.push_attractor(now, p_attr)
        self.cycle.push_velocity(now, v_attr)
        self.cycle.push_force(now, override or ForceOverride.none())
        return self.cycle_step()

    def run(self, steps: int, attractor, *, override=None, external=None) -> Record:
        """Run `steps` cycles; attractor(t) -> (pose, velocity); external(t) -> base force.

        t counts from the start of this run (the tare before it takes sim time too).
        """
        record = Record()
        t0 = self.world.time_s
        for _ in range(steps):
            t = self.world.time_s - t0
            if external is not None:
                self.world.apply_external_force(external(t))
            pose, velocity = attractor(t)
            out = self.step(pose, velocity, override)
            record.t.append(t)
            record.robot.append(self.model.forward_kinematics(self.world.arm_state().position))
            record.model.append(self.model.forward_kinematics(self.controller.theta))
            record.f_env.append(self.f_env.copy())
            record.f_vir.append(out.f_vir.copy() if out.f_vir is not None else np.zeros(4))
        return record
