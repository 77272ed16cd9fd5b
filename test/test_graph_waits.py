"""Waiting on a graph: the recorder must take messages before a recorded assembly starts."""

import time

import pytest

from assembly_rigs.graph import GraphExited, recorder_receiving, reported_rate, wait_recorder

pytestmark = pytest.mark.unit


class FakeClient:
    """Diagnostics that change after a number of spins (the graph's 1 Hz reports)."""

    def __init__(self, reports=(), every: int = 3) -> None:
        self.diagnostics = {}
        self.reports = list(reports)
        self.every = every
        self.spins = 0

    def spin_once(self, timeout_s: float) -> None:
        time.sleep(min(timeout_s, 0.005))
        self.spins += 1
        if self.reports and self.spins % self.every == 0:
            self.diagnostics['/bag_recorder'] = self.reports.pop(0)


class DeadGraph:
    class process:
        returncode = 1

    def alive(self) -> bool:
        return False


LOCKSTEP = '/ft_sensor/raw /ft_sensor/wrench /joint_commands /joint_states'


def test_the_recorder_counts_as_receiving_once_it_takes_messages_on_its_clock():
    client = FakeClient()
    assert not recorder_receiving(client)                       # no report yet
    client.diagnostics['/bag_recorder'] = {'received': '0', 'held_for_clock': '0'}
    assert not recorder_receiving(client)
    client.diagnostics['/bag_recorder'] = {'received': '40', 'held_for_clock': '40',
                                           'receiving': LOCKSTEP}
    assert not recorder_receiving(client)                       # all waiting for /clock
    client.diagnostics['/bag_recorder'] = {'received': '41', 'held_for_clock': '0',
                                           'receiving': LOCKSTEP}
    assert recorder_receiving(client)


def test_every_lockstep_topic_or_the_ones_asked_for_must_have_reached_the_recorder():
    # The sensor's and the sim's publishers matched, the controller's not yet.
    early = {'received': '900', 'held_for_clock': '0',
             'receiving': '/clock /ft_sensor/raw /ft_sensor/wrench /joint_states'}
    client = FakeClient()
    client.diagnostics['/bag_recorder'] = early
    assert not recorder_receiving(client)
    assert recorder_receiving(client, ('/joint_states', '/ft_sensor/wrench'))
    assert recorder_receiving(client, ())                       # any message will do
    client.diagnostics['/bag_recorder'] = dict(early, receiving=LOCKSTEP)
    assert recorder_receiving(client)
    assert not recorder_receiving(client, ('/joint_states', '/nac/state'))


def test_wait_recorder_returns_when_the_recorder_receives():
    client = FakeClient([{'received': '0', 'held_for_clock': '0'},
                         {'received': '12', 'held_for_clock': '12', 'receiving': LOCKSTEP},
                         {'received': '400', 'held_for_clock': '0',
                          'receiving': '/ft_sensor/raw /joint_states'},
                         {'received': '900', 'held_for_clock': '0', 'receiving': LOCKSTEP}])
    wait_recorder(client, 10.0)
    assert client.diagnostics['/bag_recorder']['received'] == '900' and not client.reports


def test_wait_recorder_gives_up_with_what_the_recorder_reported():
    client = FakeClient([{'received': '0', 'held_for_clock': '0'}], every=1)
    start = time.monotonic()
    with pytest.raises(RuntimeError, match=r"received nothing within 0.3 s .*'received': '0'"):
        wait_recorder(client, 0.3)
    assert time.monotonic() - start < 5.0
    client = FakeClient([{'received': '400', 'held_for_clock': '0',
                          'receiving': '/ft_sensor/raw /joint_states'}], every=1)
    with pytest.raises(RuntimeError, match=r'received nothing on /ft_sensor/wrench, '
                                           r'/joint_commands within 0.3 s'):
        wait_recorder(client, 0.3)


def test_wait_recorder_stops_at_once_when_the_graph_has_ended():
    with pytest.raises(GraphExited, match=r'exited \(code 1\) before the recorder received'):
        wait_recorder(FakeClient(), 60.0, DeadGraph())


class ReportingSim:
    """adept_sim's /diagnostics at a steady step rate, a report every period_s (wall)."""

    def __init__(self, steps_per_s: float, period_s: float) -> None:
        self.diagnostics = {}
        self.steps_per_s, self.period_s = steps_per_s, period_s
        self.start = time.monotonic()
        self.reports = 0

    def spin_once(self, timeout_s: float) -> None:
        time.sleep(timeout_s)
        due = int((time.monotonic() - self.start) / self.period_s)
        if due > self.reports:               # a new dict per report, as GraphClient's
            self.reports = due
            steps = int(self.steps_per_s * due * self.period_s)
            self.diagnostics['/adept_sim'] = {'step': str(steps)}


def test_the_lockstep_rate_is_measured_between_two_reports():
    # A window that ends between reports: counting the last report's steps against the
    # time since it read 0.5 s of steps over 0.62 s here (a rate 19% low).
    sim = ReportingSim(1000.0, period_s=0.25)
    rate = reported_rate(sim, 0.6, after_steps=100)
    assert rate == pytest.approx(1000.0, rel=0.05)
    assert sim.reports == 4                  # opened at 0.25 s, closed at 1.0 s (not 0.85)


def test_a_graph_that_stops_reporting_fails_the_measurement():
    sim = ReportingSim(1000.0, period_s=0.25)
    sim.spin_once(0.3)                       # one report, then silence
    sim.period_s = float('inf')
    with pytest.raises(AssertionError, match='adept_sim stopped reporting'):
        reported_rate(sim, 0.1, after_steps=100, report_timeout_s=0.5)
