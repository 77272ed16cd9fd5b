"""StopRequest: a node that owns no file gives up a stop that hangs (give_up_after_s), and
its running() follows the request and the context."""

import os
import signal
import subprocess
import sys
import time

import pytest

from assembly_rigs.graph import isolated_domain_id

pytestmark = pytest.mark.unit

HUNG_STOP = """
import sys, time
from adept_common.ros.node import StopRequest
give_up = float(sys.argv[1]) if len(sys.argv) > 1 else None
stop = StopRequest(give_up, 'hung_node').install()
print('ready', flush=True)
while not stop.event.is_set():
    time.sleep(0.01)
if len(sys.argv) > 2:     # stuck in C code that holds the GIL: no Python thread runs
    import re
    re.match(r'(a+)+$', 'a' * 40 + 'b')
time.sleep(30.0)          # a clean-up that never ends
"""


def start(*args):
    process = subprocess.Popen([sys.executable, '-c', HUNG_STOP, *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    assert process.stdout.readline().strip() == 'ready'
    return process


def test_a_hung_stop_exits_after_its_grace_and_says_so():
    process = start('0.5')
    try:
        started = time.monotonic()
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=10.0)
        took = time.monotonic() - started
        stderr = process.stderr.read()
    finally:
        process.kill()
        process.wait()
    assert code == 1 and took >= 0.5
    assert 'Timeout (0:00:00.500000)!' in stderr
    assert 'in <module>' in stderr                    # the main thread's stack


def test_a_stop_stuck_in_c_code_holding_the_gil_exits_too():
    process = start('0.5', 'hold_the_gil')
    try:
        process.send_signal(signal.SIGTERM)
        code = process.wait(timeout=10.0)
        stderr = process.stderr.read()
    finally:
        process.kill()
        process.wait()
    assert code == 1 and 'Timeout (0:00:00.500000)!' in stderr
    assert 'in <module>' in stderr


ALLOWED_STOP = """
import sys, time
from adept_common.ros.node import StopRequest, allow_stop_time
stop = StopRequest(0.5, 'waiting_node').install()
allow_stop_time(0.1)      # no stop under way: arms nothing
time.sleep(0.3)
print('ready', flush=True)
while not stop.event.is_set():
    time.sleep(0.01)
allow_stop_time(float(sys.argv[1]))     # a bounded wait it must finish
time.sleep(float(sys.argv[2]))
print('finished', flush=True)
"""


@pytest.mark.parametrize('allowed_s, waits_s, finishes', [(2.0, 1.0, True), (1.0, 30.0, False)])
def test_a_stop_that_must_wait_gives_itself_that_long(allowed_s, waits_s, finishes):
    process = subprocess.Popen([sys.executable, '-c', ALLOWED_STOP, str(allowed_s),
                                str(waits_s)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=dict(os.environ))
    try:
        assert process.stdout.readline().strip() == 'ready'    # alive 0.2 s after allow
        started = time.monotonic()
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=10.0)
        took = time.monotonic() - started
        stdout, stderr = process.communicate()
    finally:
        process.kill()
        process.wait()
    if finishes:                     # past the 0.5 s give-up, within what it allowed
        assert (code, stdout.strip()) == (0, 'finished') and took >= waits_s, stderr
        assert 'Timeout' not in stderr
    else:                            # a wait past what it allowed still gives up
        assert code == 1 and allowed_s <= took < 5.0
        assert 'Timeout (0:00:01)!' in stderr and 'in <module>' in stderr


def test_without_a_grace_the_hung_stop_waits():
    process = start()
    try:
        process.send_signal(signal.SIGTERM)
        with pytest.raises(subprocess.TimeoutExpired):
            process.wait(timeout=1.5)
    finally:
        process.kill()
        process.wait()


RUNNING = """
import rclpy
from adept_common.ros.node import StopRequest
stop = StopRequest()
seen = [stop.running()]                   # before rclpy.init: no valid context
rclpy.init()
seen += [stop.running(), stop.running()]
rclpy.shutdown()                          # the spin loop's context is gone
seen.append(stop.running())
rclpy.init()                              # a new default context
seen.append(stop.running())
rclpy.try_shutdown()
seen.append(stop.running())
rclpy.init()
stop.event.set()                          # SIGINT or SIGTERM
seen.append(stop.running())
rclpy.shutdown()
print(seen)
"""


def test_running_follows_the_stop_request_and_each_context_it_spins_on():
    env = dict(os.environ, ROS_DOMAIN_ID=str(isolated_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run([sys.executable, '-c', RUNNING], capture_output=True, text=True,
                          env=env, timeout=60.0)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str([False, True, True, False, True, False, False])
