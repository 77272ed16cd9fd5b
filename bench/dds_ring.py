"""The middleware's floor under the lockstep chain: a bare three-process ring, by reader QoS.

A diagnostic, not in `make bench` (README "Benchmark"). Three processes repeat the lockstep
pattern with no work at all: `sim` publishes a JointState and a WrenchStamped (as adept_sim
its state and raw reading), `sensor` takes both and answers the wrench (ft_sensor), `control`
answers the pair of state and wrench with a JointState (nac_controller), and `sim` publishes
the next step when that comes in. EventsExecutor, raw subscriptions, the writers reliable
with the lockstep publishers' QoS; the readers reliable (LOCKSTEP_QOS) or best effort
(LOOP_READER_QOS, as the graph's own readers are), the two alternately. Each ring runs in
its own ROS domain, localhost only, and every process is stopped when it ends or fails.
Prints a table, then one JSON line.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

READERS = ('reliable', 'best_effort')
WARMUP_STEPS = 1000


def role_main(role: str, readers: str, steps: int) -> None:
    """Run one process of the ring; `sim` prints the steps per second of `steps` steps."""
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from adept_common.ros.qos import LOCKSTEP_PUB_QOS, LOCKSTEP_QOS, LOOP_READER_QOS
    reader_qos = LOCKSTEP_QOS if readers == 'reliable' else LOOP_READER_QOS
    rclpy.init()
    node = rclpy.create_node(f'ring_{role}')
    state = serialize_message(JointState(name=['joint1', 'joint2', 'joint3', 'joint4'],
                                         position=[0.0] * 4, velocity=[0.0] * 4,
                                         effort=[0.0] * 4))
    wrench = serialize_message(WrenchStamped())

    def writer(msg_type, topic):
        return node.create_publisher(msg_type, topic, LOCKSTEP_PUB_QOS).handle

    def reader(msg_type, topic, callback):
        node.create_subscription(msg_type, topic, callback, reader_qos, raw=True)

    done = []
    if role == 'sim':
        states, raws = writer(JointState, 'ring/state'), writer(WrenchStamped, 'ring/raw')
        count, marks = [0], {}

        def step() -> None:
            states.publish_raw(state)
            raws.publish_raw(wrench)

        def on_command(_data) -> None:
            count[0] += 1
            if count[0] in (WARMUP_STEPS, WARMUP_STEPS + steps):
                marks[count[0]] = time.monotonic()
            if count[0] == WARMUP_STEPS + steps:
                rate = steps / (marks[WARMUP_STEPS + steps] - marks[WARMUP_STEPS])
                print(f'{rate:.1f}', flush=True)
                done.append(True)
                return
            step()
        reader(JointState, 'ring/command', on_command)
        started = []

        def start() -> None:
            # once the state's two readers (sensor, control) and the raw's one match
            if not started and states.get_subscription_count() >= 2 \
                    and raws.get_subscription_count() >= 1:
                started.append(True)
                time.sleep(0.5)      # the other processes' matches of the answers
                step()
        node.create_timer(0.1, start)
    elif role == 'sensor':
        wrenches = writer(WrenchStamped, 'ring/wrench')
        reader(JointState, 'ring/state', lambda _data: None)       # as ft_sensor's
        reader(WrenchStamped, 'ring/raw', lambda _data: wrenches.publish_raw(wrench))
    else:
        commands = writer(JointState, 'ring/command')
        got = {'state': 0, 'wrench': 0}

        def on(kind):
            def callback(_data) -> None:
                got[kind] += 1
                if got['state'] == got['wrench']:
                    commands.publish_raw(state)
            return callback
        reader(JointState, 'ring/state', on('state'))
        reader(WrenchStamped, 'ring/wrench', on('wrench'))
    executor = EventsExecutor()
    executor.add_node(node)
    while not done:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


def ring_rate(readers: str, steps: int, timeout_s: float) -> float:
    """Start the three processes, return the sim's steps per second (NaN if it stalls)."""
    from assembly_rigs.graph import isolated_domain_id, isolated_env
    env = isolated_env(isolated_domain_id())
    command = [sys.executable, os.path.abspath(__file__), '--role']
    others = [subprocess.Popen(command + [role, '--readers', readers], env=env,
                               stdout=subprocess.DEVNULL) for role in ('sensor', 'control')]
    try:
        done = subprocess.run(command + ['sim', '--readers', readers, '--steps', str(steps)],
                              env=env, capture_output=True, text=True, timeout=timeout_s)
        return float(done.stdout.strip().splitlines()[-1]) if done.returncode == 0 \
            else float('nan')
    except subprocess.TimeoutExpired:
        return float('nan')
    finally:
        for process in others:
            process.kill()
            process.wait()


def main(argv=None) -> None:
    """Alternate the two reader QoS for --rounds rings; print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=3, help='rings per reader QoS')
    parser.add_argument('--steps', type=int, default=5000, help='timed steps per ring')
    parser.add_argument('--timeout-s', type=float, default=60.0, help='per ring')
    parser.add_argument('--role', choices=('sim', 'sensor', 'control'), help=argparse.SUPPRESS)
    parser.add_argument('--readers', choices=READERS, default='reliable',
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.steps < 1:
        parser.error('--rounds and --steps must be at least 1')
    if args.role:
        role_main(args.role, args.readers, args.steps)
        return
    rates = {readers: [] for readers in READERS}
    for _ in range(args.rounds):
        for readers in READERS:
            rates[readers].append(ring_rate(readers, args.steps, args.timeout_s))
    print(f'bare three-process lockstep ring, {args.steps} steps per ring, '
          f'{args.rounds} rings each, alternated')
    print(f"{'readers':<12} {'steps/s per ring':<36} median")
    medians = {}
    for readers, values in rates.items():
        medians[readers] = statistics.median(values)
        print(f"{readers:<12} {', '.join(f'{v:.0f}' for v in values):<36} "
              f'{medians[readers]:.0f}')
    print(json.dumps({'steps': args.steps, 'rounds': args.rounds,
                      **{f'{r}_steps_per_s': [round(v, 1) for v in rates[r]] for r in READERS},
                      **{f'{r}_median': round(medians[r], 1) for r in READERS}}))


if __name__ == '__main__':
    main()
