"""Isolated ROS domain ids: no two live processes get the same one, picks in one differ."""

import subprocess
import sys

import pytest

from assembly_rigs.graph import DOMAIN_IDS, isolated_domain_id

pytestmark = pytest.mark.unit

HOLDER = """
import sys
from assembly_rigs.graph import isolated_domain_id
print(' '.join(str(isolated_domain_id()) for _ in range(30)), flush=True)
sys.stdin.read()          # hold the leases until the test closes stdin
"""

EXHAUST = """
from assembly_rigs.graph import isolated_domain_id
picks = []
while not picks or picks[-1] not in picks[:-1]:
    picks.append(isolated_domain_id())
print(' '.join(map(str, picks)))
"""


def test_live_processes_never_share_a_domain_and_picks_in_one_differ():
    holder = subprocess.Popen([sys.executable, '-c', HOLDER], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        held = {int(v) for v in holder.stdout.readline().split()}
        assert len(held) == 30 and all(1 <= d <= DOMAIN_IDS for d in held)
        mine = [isolated_domain_id() for _ in range(30)]
        assert len(set(mine)) == 30 and not held & set(mine)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)


def test_with_every_id_held_a_process_takes_its_oldest_pick_again():
    out = subprocess.run([sys.executable, '-c', EXHAUST], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    picks = [int(v) for v in out.split()]
    assert len(set(picks[:-1])) == len(picks) - 1 <= DOMAIN_IDS
    assert picks[-1] == picks[0]
