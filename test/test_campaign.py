"""Campaigns: grids and validation, resume, both engines, the report, errors, Ctrl-C."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

import pytest
import yaml

from assembly_rigs import campaign
from assembly_rigs.campaign import CampaignError, CampaignSpec, grid_rows, Row

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    return 'press_release'


def toy_spec(task, *, trials=2, seed=0, grid=None):
    return CampaignSpec(task=task, trials=trials, seed=seed,
                        rows=grid_rows(grid or {'press_force_n': [15.0, 25.0]}, {}))


@pytest.mark.unit
def test_grids_multiply_and_keep_the_fixed_values():
    rows = grid_rows({'controller': ['nac', 'ifc'], 'rcc': ['compliant', 'locked']},
                     {'worn': True})
    assert [r.label for r in rows] == ['controller=nac, rcc=compliant',
                                       'controller=nac, rcc=locked',
                                       'controller=ifc, rcc=compliant',
                                       'controller=ifc, rcc=locked']
    assert all(r.values['worn'] is True for r in rows)
    assert campaign.parse_grid(['press_force_n=15,25.5', 'rcc=locked']) == {
        'press_force_n': [15, 25.5], 'rcc': ['locked']}
    spec = CampaignSpec(task='t', rows=rows, trials=3, seed=10)
    assert spec.keys()[:3] == [(rows[0].label, 10), (rows[0].label, 11), (rows[0].label, 12)]
    assert len(spec.keys()) == 12                   # the same seeds in every row
    with pytest.raises(CampaignError, match='--grid needs NAME=V1,V2'):
        campaign.parse_grid(['rcc'])


@pytest.mark.unit
def test_bad_input_stops_before_any_trial(toy, tmp_path):
    cases = [(CampaignSpec(task='jigsaw', rows=(Row('a', {}),), trials=1),
              "unknown task 'jigsaw'"),
             (toy_spec(toy, grid={'press_forse_n': [1.0]}),
              'unknown press_release parameter.*press_forse_n'),
             (toy_spec(toy, grid={'press_force_n': [15.0, 500.0]}),
              r"row 'press_force_n=500.0': press_force_n must lie in \[1, 60\]"),
             (toy_spec(toy, grid={'controller': ['magic']}), 'controller must be one of')]
    for spec, message in cases:
        with pytest.raises(CampaignError, match=message):
            campaign.run_campaign(spec, tmp_path / 'c', progress=False)
        assert not (tmp_path / 'c' / campaign.RESULTS).exists()


@pytest.mark.closed_loop
def test_a_resumed_campaign_runs_only_the_missing_trials(toy, tmp_path):
    spec = toy_spec(toy, trials=2)
    folder = tmp_path / 'c'
    folder.mkdir()
    campaign.write_spec(folder, spec, 'local')
    done = {'task': toy, 'seed': 0, 'success': True, 'outcome': 'assembled',
            'total_time_s': 1.0, 'figures': {'marker': 'from before'}}
    for label in [r.label for r in spec.rows]:
        campaign.append_result(folder, {'row': label, 'seed': 0, 'values': {},
                                        'result': dict(done)})
    outcome = campaign.run_campaign(spec, folder, progress=False, workers=2)
    assert outcome == {'done': 4, 'total': 4, 'ran': 2, 'interrupted': False}
    records = campaign.load_results(folder)
    assert sorted((r['row'], r['seed']) for r in records) == sorted(spec.keys())
    assert sum(r['result']['figures'].get('marker') == 'from before' for r in records) == 2
    again = campaign.run_campaign(spec, folder, progress=False)
    assert again['ran'] == 0                               # nothing runs twice


@pytest.mark.closed_loop
def test_both_engines_give_identical_trials_and_errors_are_recorded(toy, tmp_path):
    spec = CampaignSpec(task=toy, trials=1, seed=0, rows=(
        Row('ok', {'press_force_n': 20.0}), Row('ifc', {'controller': 'ifc'})))
    local = campaign.run_campaign(spec, tmp_path / 'local', progress=False)
    ray = campaign.run_campaign(spec, tmp_path / 'ray', engine='ray', workers=2,
                                progress=False)
    assert local['ran'] == ray['ran'] == 2

    def results(folder):
        out = {}
        for record in campaign.load_results(folder):
            record['result'].pop('wall_time_s')
            out[(record['row'], record['seed'])] = record['result']
        return out
    assert results(tmp_path / 'local') == results(tmp_path / 'ray')
    broken = CampaignSpec(task=toy, trials=2, seed=998, rows=(Row('r', {}),))
    campaign.run_campaign(broken, tmp_path / 'broken', progress=False)
    records = {r['seed']: r['result'] for r in campaign.load_results(tmp_path / 'broken')}
    assert records[998]['outcome'] == 'assembled'          # the campaign went on
    assert records[999]['outcome'] == 'error'
    assert 'seed 999 has no plate' in records[999]['reason']


@pytest.mark.unit
def test_graph_parameter_files_carry_the_types_the_nodes_declare(toy):
    # --set press_force_n=20 parses as 20: offline coerces it, but a node refuses an INTEGER
    # for a DOUBLE parameter and cannot start (a campaign through the graph then waited).
    from assembly_rigs.trial import ros_values
    fixture, assembly = ros_values(toy, {'press_force_n': 20, 'controller': 'ifc'})
    assert fixture == {} and assembly == {'press_force_n': 20.0, 'controller': 'ifc'}
    assert isinstance(assembly['press_force_n'], float)
    fixture, assembly = ros_values('peg_in_hole', {'hole_offsets': (0, 0.01), 'layers': 2,
                                                   'search_force_n': 25})
    assert fixture == {'hole_offsets': [0.0, 0.01], 'layers': 2}
    assert [type(v) for v in fixture['hole_offsets']] == [float, float]
    assert isinstance(fixture['layers'], int) and assembly == {'search_force_n': 25.0}


@pytest.mark.unit
def test_through_picks_the_graph_and_its_processes(monkeypatch):
    from assembly_rigs import demo
    calls = []

    def fake_run(task, **kwargs):
        calls.append((task, kwargs))
        return {'task': task, 'seed': kwargs['seed'], 'success': True, 'outcome': 'assembled',
                'total_time_s': 1.0, 'figures': {}}
    monkeypatch.setattr(demo, 'run', fake_run)
    for through in ('graph', 'graph-single'):
        result = campaign.run_trial('press_release', {'press_force_n': 20.0}, 4, through)
        assert result['outcome'] == 'assembled'
    assert [(task, kwargs['seed'], kwargs['values'], kwargs['single_process'])
            for task, kwargs in calls] == [
        ('press_release', 4, {'press_force_n': 20.0}, False),
        ('press_release', 4, {'press_force_n': 20.0}, True)]
    with pytest.raises(CampaignError, match='through must be one of offline, graph, '
                       "graph-single; got 'graph-one'"):
        campaign.validate(CampaignSpec(task='forward_clutch', rows=(Row('a', {}),),
                                       trials=1, through='graph-one'))


@pytest.mark.graph
def test_a_campaign_through_the_graph_in_processes_and_in_one(toy, tmp_path):
    from assembly_rigs.graph import isolated_domain_id, make_client
    rows = (Row('press', {'press_force_n': 20.0}),)
    offline = campaign.run_trial(toy, {'press_force_n': 20.0}, 3)
    # The driver uses rclpy itself (as after any graph test in this process): a worker forked
    # from it hung in rclpy.init. Should one hang, SIGINT stops its campaign after 90 s.
    client = make_client(isolated_domain_id(), lockstep_topics=False)
    outcomes = {}
    try:
        for through in ('graph', 'graph-single'):
            watchdog = threading.Timer(90.0, os.kill, (os.getpid(), signal.SIGINT))
            watchdog.start()
            try:
                outcomes[through] = campaign.run_campaign(
                    CampaignSpec(task=toy, trials=1, seed=3, through=through, rows=rows),
                    tmp_path / through, workers=1, progress=False)
            finally:
                watchdog.cancel()
    finally:
        client.close()
    for through, outcome in outcomes.items():
        folder = tmp_path / through
        assert outcome == {'done': 1, 'total': 1, 'ran': 1, 'interrupted': False}
        [record] = campaign.load_results(folder)
        result = record['result']
        assert (record['row'], record['seed']) == ('press', 3)
        assert result['outcome'] == 'assembled', result
        # A graph trial is not the offline one (it starts on another step), the same task.
        assert result['figures']['press_force_mean_n'] == pytest.approx(
            offline['figures']['press_force_mean_n'], abs=1.0)
        assert yaml.safe_load((folder / 'spec.yaml').read_text())['through'] == through
        assert f'seeds 3..3, {through}' in campaign.report(folder)


@pytest.mark.unit
def test_the_report_from_a_results_file(tmp_path):
    spec = CampaignSpec(task='peg_in_hole', trials=3, seed=0, name='fixed', rows=(
        Row('thesis', {'strategy': 'thesis'}, {'n': 3, 'mean_s': 140.0}),
        Row('improved', {'strategy': 'improved'})))
    (tmp_path / 'spec.yaml').write_text(yaml.safe_dump(spec.to_dict()))
    times = {'thesis': [30.0, 40.0, None], 'improved': [10.0, 12.0, 14.0]}
    for label, values in times.items():
        for seed, t in enumerate(values):
            result = {'success': t is not None, 'outcome': 'assembled' if t else 'failed',
                      'total_time_s': t if t else 900.0, 'reason': '' if t else 'timeout',
                      'figures': {'peak_force_n': 100.0 + seed}}
            campaign.append_result(tmp_path, {'row': label, 'seed': seed, 'values': {
                'strategy': label}, 'result': result})
    table = campaign.report(tmp_path)
    lines = table.splitlines()
    assert '| thesis | 2/3 (1 failed) | 35.00 +- 7.07 | 40.0 | 101.0 | 140 s |' in lines
    assert '| improved | 3/3 | 12.00 +- 2.00 | 14.0 | 101.0 |  |' in lines
    csv = (tmp_path / 'results.csv').read_text().splitlines()
    assert csv[0].startswith('row,seed,strategy,outcome') and len(csv) == 7
    assert (tmp_path / 'boxplot.png').stat().st_size > 1000
    assert (tmp_path / 'table.md').read_text() == table


@pytest.mark.unit
def test_the_thesis_tables_are_listed_with_their_state():
    listing = campaign.thesis_list()
    assert 'table4.2' in listing and 'forward_clutch' in listing
    spec = campaign.thesis_spec('table4.2')
    assert [r.label for r in spec.rows] == ['IFC, RCC compliant', 'NAC, RCC locked',
                                            'NAC, RCC compliant']
    assert len(spec.keys()) == 90 and spec.rows[2].thesis['mean_s'] == 3.6
    assert len(campaign.thesis_spec('table4.1').keys()) == 32 + 23     # the thesis' counts
    with pytest.raises(CampaignError, match="no reproduction 'table9'"):
        campaign.thesis_spec('table9')


@pytest.mark.closed_loop
def test_ctrl_c_stops_cleanly_and_the_campaign_resumes(toy, tmp_path):
    folder = tmp_path / 'c'
    command = [sys.executable, '-m', 'assembly_rigs.campaign', 'run', '--task', toy,
               '--trials', '6', '--out', str(folder), '--workers', '1', '--no-progress']
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and len(campaign.load_results(folder)) < 1:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=60)
    assert process.returncode == 130, out
    assert 'Traceback' not in out and 'campaign resume' in out
    first = campaign.load_results(folder)
    assert 1 <= len(first) < 6
    resumed = subprocess.run([sys.executable, '-m', 'assembly_rigs.campaign', 'resume',
                              str(folder), '--no-progress'], capture_output=True, text=True,
                             timeout=120)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    seeds = [r['seed'] for r in campaign.load_results(folder)]
    assert sorted(seeds) == list(range(6))                 # every trial once
    assert json.loads((folder / 'summary.json').read_text())[0]['trials'] == 6


def descendants(pid: int) -> set:
    """Every live process below pid (from /proc)."""
    children = {}
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def alive(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.graph
@pytest.mark.parametrize('through', ['graph', 'graph-single'])
def test_ctrl_c_of_a_campaign_through_the_graph_stops_its_graphs(toy, tmp_path, through):
    # The terminal's Ctrl-C reaches the campaign's process group: the driver and its workers,
    # not the graphs (their own sessions); the graphs must stop all the same.
    command = [sys.executable, '-m', 'assembly_rigs.campaign', 'run', '--task', toy,
               '--trials', '4', '--set', 'press_force_n=20', '--through', through,
               '--out', str(tmp_path / 'c'), '--no-progress']
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True)
    graphs = set()
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not graphs:
            graphs = {p for p in descendants(process.pid)
                      if b'assembly_rigs.bringup' in Path(f'/proc/{p}/cmdline').read_bytes()}
            time.sleep(0.05)
        assert graphs, 'no trial started its graph'
        time.sleep(1.0)
        graphs |= descendants(process.pid) - {process.pid}
        os.killpg(process.pid, signal.SIGINT)
        out, _ = process.communicate(timeout=60)
        assert process.returncode == 130, out
        assert 'Traceback' not in out and 'campaign resume' in out
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and any(alive(p) for p in graphs):
            time.sleep(0.1)
        assert not [p for p in graphs if alive(p)], 'processes of the graphs ran on'
    finally:
        process.kill()
        for pid in graphs:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.unit
def test_workers_die_on_the_drivers_terminate_even_though_they_fork_from_it():
    # Workers fork from the driver after it installed its stop handlers: without resetting
    # SIGTERM a running trial would only note the driver's terminate() and finish first,
    # so Ctrl-C would wait for every running trial.
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sig in previous:
            signal.signal(sig, lambda signum, frame: None)      # as run_campaign does
        with campaign._sigint_held():            # while the driver starts a worker
            assert signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
            campaign._ignore_sigint()                             # the pool's initializer
            # a worker (forked or spawned) inherits the blocked mask; its set-up releases it
            assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@pytest.mark.unit
def test_ctrl_c_during_the_checks_stops_before_the_first_trial(toy, tmp_path, monkeypatch):
    # The checks import the task's modules (a second or so): Ctrl-C there is a stop too.
    checked = campaign.validate

    def checks_then_ctrl_c(spec):
        checked(spec)
        os.kill(os.getpid(), signal.SIGINT)
    monkeypatch.setattr(campaign, 'validate', checks_then_ctrl_c)
    before = signal.getsignal(signal.SIGINT)
    outcome = campaign.run_campaign(toy_spec(toy), tmp_path / 'c', progress=False)
    assert outcome == {'done': 0, 'total': 4, 'ran': 0, 'interrupted': True}
    assert campaign.load_results(tmp_path / 'c') == []
    assert campaign.read_spec(tmp_path / 'c').task == toy        # resumable
    assert signal.getsignal(signal.SIGINT) is before
