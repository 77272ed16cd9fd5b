"""What a resting stack of layer-sized boxes costs Bullet's solver, by how the bodies are built.

A diagnostic, not in `make bench` (README "Benchmark"): N boxes of a layer's size and mass
stacked on a plane, the world's solver settings (1 ms, 100 iterations, cone friction,
friction anchors), each built three ways: a rigid body (pybullet's maximal coordinates), a
single-body multibody, and a multibody whose box is a fixed link (how
adept_sim/fixtures/layers.py builds a layer: its base carries the holed mesh, the link the
box the other layers touch). Physics per step after the stack settles. Prints a table, then
one JSON line.
"""

import argparse
import json
import time

import pybullet as pb

HALF_EXTENTS_M = (0.06, 0.06, 0.0055)
MASS_KG = 0.15
BUILDS = ('rigid', 'multibody', 'multibody_with_link')


def build(client: int, kind: str, z: float, shape: int) -> int:
    """Create one box of the stack; return its body id."""
    if kind == 'rigid':
        return pb.createMultiBody(MASS_KG, shape, -1, [0, 0, z], useMaximalCoordinates=True,
                                  physicsClientId=client)
    if kind == 'multibody':
        return pb.createMultiBody(MASS_KG, shape, -1, [0, 0, z], physicsClientId=client)
    return pb.createMultiBody(
        MASS_KG, -1, -1, [0, 0, z], linkMasses=[1e-3], linkCollisionShapeIndices=[shape],
        linkVisualShapeIndices=[-1], linkPositions=[[0, 0, 0]],
        linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]],
        linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
        linkJointTypes=[pb.JOINT_FIXED], linkJointAxis=[[0, 0, 1]], physicsClientId=client)


def physics_us_per_step(kind: str, boxes: int, steps: int) -> tuple:
    """Settle a stack for 500 steps, then time `steps`; return (us per step, contacts)."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setPhysicsEngineParameter(fixedTimeStep=1e-3, numSolverIterations=100,
                                     enableConeFriction=1, deterministicOverlappingPairs=1,
                                     physicsClientId=client)
        pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client),
                           physicsClientId=client)
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=HALF_EXTENTS_M,
                                        physicsClientId=client)
        for i in range(boxes):
            z = HALF_EXTENTS_M[2] * (1 + 2 * i) + 1e-5
            body = build(client, kind, z, shape)
            for link in (-1, 0) if kind == 'multibody_with_link' else (-1,):
                pb.changeDynamics(body, link, lateralFriction=0.3, frictionAnchor=1,
                                  physicsClientId=client)
        for _ in range(500):
            pb.stepSimulation(physicsClientId=client)
        start = time.perf_counter()
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=client)
        spent = time.perf_counter() - start
        return 1e6 * spent / steps, len(pb.getContactPoints(physicsClientId=client))
    finally:
        pb.disconnect(client)


def main(argv=None) -> None:
    """Time each build, in turn, `--repeats` times; print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--boxes', type=int, default=6)
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    if args.boxes < 1 or args.steps < 1 or args.repeats < 1:
        parser.error('--boxes, --steps and --repeats must be at least 1')
    runs = {kind: [] for kind in BUILDS}
    contacts = {}
    for _ in range(args.repeats):
        for kind in BUILDS:                      # in turn: the machine's drift falls on all
            us, contacts[kind] = physics_us_per_step(kind, args.boxes, args.steps)
            runs[kind].append(us)
    medians = {kind: sorted(v)[len(v) // 2] for kind, v in runs.items()}
    print(f'{args.boxes} resting boxes, {args.steps} steps, median of {args.repeats}')
    print(f"{'build':22s} {'us/step':>8s} {'contacts':>9s}")
    for kind in BUILDS:
        print(f'{kind:22s} {medians[kind]:8.1f} {contacts[kind]:9d}')
    figures = {kind: round(us, 1) for kind, us in medians.items()}
    print(json.dumps({'boxes': args.boxes, 'us_per_step': figures, 'contacts': contacts}))


if __name__ == '__main__':
    main()
