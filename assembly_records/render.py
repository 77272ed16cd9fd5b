"""Render a recorded run as an animated GIF: a PyBullet camera on the robot and fixture.

The robot is posed from /joint_states, the fixture of the recorded task (any registered
assembly) built from /scene/task with its part in the gripper, and its movable bodies placed
from /scene/markers; TinyRenderer (no display needed), frames written by Pillow.
"""

from bisect import bisect_right
import math

import numpy as np
import pybullet as pb

from adept_common.resources import share_file
from adept_common.timebase import NANOSECONDS as NS
from assembly_records.bag import decode


def _latest(times: list, t: float) -> int:
    return max(0, bisect_right(times, t) - 1)


def _state_at(events: list, t: float) -> str:
    state = ''
    for event in events:
        if event['time'] <= t:
            state = event['to']
    return state


def render_gif(run: dict, out, *, fps: float = 10.0, speed: float = 2.0, width: int = 320,
               height: int = 240, max_frames: int = 300) -> int:
    """Write the GIF; return the number of frames."""
    from PIL import Image, ImageDraw

    import json

    from adept_common import registry
    from adept_sim.parts import PEG
    from adept_sim.plant import load_plant
    from adept_sim.world import AdeptWorld
    from assembly_records.bag import BagError
    if not len(run['t']):
        raise BagError('nothing to render: no /joint_states in the bag')
    if not (fps > 0 and speed > 0 and width >= 16 and height >= 16 and max_frames >= 1):
        raise BagError('render needs fps, speed > 0, a size of at least 16 px, frames >= 1')
    spec = registry.fixture(json.loads(run['task'])['name']) if run['task'] else None
    world = AdeptWorld(share_file('urdf/adept_one.urdf'),
                       load_plant(share_file('config/plant.yaml')),
                       part=spec.part if spec is not None else PEG)
    try:
        fixture = None
        target = (0.45, 0.3, 0.15)
        if spec is not None:
            fixture = spec.build(world, spec.task_from_json(run['task']))
            target = _centre(fixture, world.client, target)
        view = pb.computeViewMatrixFromYawPitchRoll(target, 0.75, 40.0, -30.0, 0.0, 2,
                                                    physicsClientId=world.client)
        projection = pb.computeProjectionMatrixFOV(50.0, width / height, 0.05, 5.0,
                                                   physicsClientId=world.client)
        stamps = sorted(run['joints'])
        times = [s / NS for s in stamps]
        marker_times = [t / NS for t, _ in run['markers']]
        start, end = times[0], times[-1]
        count = min(max_frames, max(1, int(math.ceil((end - start) / speed * fps))))
        frames = []
        for k in range(count):
            t = start + k * speed / fps
            world.reset(run['joints'][stamps[_latest(times, t)]])
            if fixture is not None and marker_times:
                markers = decode(run['markers'][_latest(marker_times, t)][1])
                poses = {(m.ns, m.id): ((m.pose.position.x, m.pose.position.y,
                                         m.pose.position.z),
                                        (m.pose.orientation.x, m.pose.orientation.y,
                                         m.pose.orientation.z, m.pose.orientation.w))
                         for m in markers.markers}
                fixture.show(world.client, poses)
            image = pb.getCameraImage(width, height, view, projection,
                                      renderer=pb.ER_TINY_RENDERER,
                                      physicsClientId=world.client)[2]
            frame = Image.fromarray(np.reshape(np.asarray(image, np.uint8),
                                               (height, width, 4))[:, :, :3])
            ImageDraw.Draw(frame).text((4, 4), f'{t:6.2f} s  {_state_at(run["events"], t)}',
                                       fill=(0, 0, 0))
            frames.append(frame)
        frames[0].save(out, save_all=True, append_images=frames[1:],
                       duration=int(round(1000 / fps)), loop=0)
        return len(frames)
    finally:
        world.close()


def _centre(fixture, client: int, default: tuple) -> tuple:
    """Return a camera target a little above the middle of the fixture's shapes."""
    shapes = fixture.shapes(client)
    if not shapes:
        return default
    points = np.array([shape.position for shape in shapes])
    middle = (points.min(axis=0) + points.max(axis=0)) / 2
    return (float(middle[0]), float(middle[1]), float(points[:, 2].max()) + 0.02)
