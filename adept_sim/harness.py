"""Closed loop without ROS: world, JR3 chain and a controller core, stepped together.

For tests and benchmarks of the control laws (same cores the nodes run, no messaging).
"""

from dataclasses import dataclass, field

import numpy as np
import yaml

from adept_nac.admittance import AdmittanceController, AdmittanceGains, ForceOverride
from adept_nac.control import actuator_command, IdentifiedParams
from adept_nac.resources import share_file
from adept_nac.robot_model import RobotModel
from adept_sim.ft_processing import FtConfig, FtProcessor, rotation_z, wrench_to_base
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
    """A world and an admittance controller stepped in one loop at 1 kHz."""

    def __init__(self, *, mode: str, gains: AdmittanceGains, q0, seed: int = 0,
                 noise: bool = False, scene=None) -> None:
        urdf = share_file('urdf/adept_one.urdf')
        self.world = AdeptWorld(urdf, load_plant(share_file('config/plant.yaml')))
        self.world.reset(np.asarray(q0, float))
        # scene(world) adds fixtures before the tare, so that they settle during it.
        self.scene = scene(self.world) if scene is not None else None
        self.model = RobotModel.from_file(urdf)
        self.ident = IdentifiedParams.load(share_file('config/identified.yaml'))
        self.controller = AdmittanceController(self.model, self.ident, gains, dt_s=1e-3,
                                               mode=mode)
        self.sensor = FtProcessor(board_config(noise=noise), seed=seed)
        self.sensor_yaw0 = self.model.flange_frame_yaw_offset('jr3_sensor')
        self.world.set_brake(True)
        for _ in range(TARE_STEPS):
            self.world.step(np.zeros(4))
            self.sensor.process(self.world.raw_sensor())
        self.sensor.tare()
        self.world.set_brake(False)
        self.f_env = np.zeros(4)

    def close(self) -> None:
        """Release the PyBullet client."""
        self.world.close()

    def step(self, p_attr, v_attr=np.zeros(4), override: ForceOverride = None, *,
             enabled: bool = True):
        """One cycle: sense, control, actuate. Returns the StepInfo of the controller.

        enabled False: zero effort this cycle (the controller's model restarts at the robot).
        """
        state = self.world.arm_state()
        q = state.position
        wrench = wrench_to_base(self.sensor.process(self.world.raw_sensor()),
                                rotation_z(q[0] + q[1] + q[3] + self.sensor_yaw0))
        self.f_env = wrench[[0, 1, 2, 5]]
        if not enabled:
            self.controller.reset(q)
            self.world.step(np.zeros(4))
            return None
        tau, friction_ff, info = self.controller.update(
            q, state.velocity, p_attr, v_attr, self.f_env, override or ForceOverride.none())
        self.world.step(actuator_command(tau, self.model.coupling, self.ident,
                                         friction_ff=friction_ff))
        return info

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
            info = self.step(pose, velocity, override)
            record.t.append(t)
            record.robot.append(self.model.forward_kinematics(self.world.arm_state().position))
            theta = self.controller.theta
            record.model.append(self.model.forward_kinematics(theta))
            record.f_env.append(self.f_env.copy())
            record.f_vir.append(info.f_vir.copy())
        return record
