"""campaign: seeded trials of an assembly over variants, in parallel, resumable; thesis tables.

A campaign is rows (variants: values of the task's `<task>.*` parameters, from a grid or
listed) times trials (seeds seed .. seed + trials - 1, the same seeds in every row, so rows
compare on the same tasks). A trial is a pure function of (task, values, seed) -> result
JSON, run offline on the closed loop (default) or through a real node graph in its own ROS
domain (`graph`: a process per node; `graph-single`: bringup --single-process); engines: a
local process pool (default, one worker per core) or Ray (the same trial function as Ray
tasks, on a local instance or a cluster).

Every finished trial is appended to results.jsonl in the campaign folder at once, so an
interrupted campaign resumes and skips what is done; the folder also gets spec.yaml (with
the package version and git revision), results.csv, table.md (the thesis' layout: a row
per variant, successes, mean +- sd time, peak force, the thesis' figure beside ours) and
boxplot.png (time per row). Bad input (an unknown task or parameter, a value the
parameter's validation refuses) stops before any trial runs; a trial that raises is
recorded with outcome `error` and its message, and the campaign goes on.
"""

import argparse
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
import contextlib
from dataclasses import dataclass, field
import itertools
import json
import math
import multiprocessing
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time

import yaml

from adept_common import registry
from adept_common.params import ParamError

RESULTS = 'results.jsonl'
THROUGH = ('offline', 'graph', 'graph-single')
THROUGH_HELP = ('offline (default); graph: a process per node; '
                'graph-single: the graph in one process')
ENGINES = ('local', 'ray')


class CampaignError(ValueError):
    """A campaign that cannot run: bad spec, unknown task or parameter, refused value."""


@dataclass(frozen=True)
class Row:
    """One variant: a label, its parameter values, and the thesis' figure for it (if any)."""

    label: str
    values: dict
    thesis: dict = field(default_factory=dict)    # {'n', 'successes', 'mean_s', 'sd_s'}


@dataclass(frozen=True)
class CampaignSpec:
    """What to run: task, rows, trials per row, first seed, offline or through a graph."""

    task: str
    rows: tuple
    trials: int
    seed: int = 0
    through: str = 'offline'
    name: str = ''
    timeout_s: float = 900.0

    def keys(self) -> list:
        """(row label, seed) of every trial, row by row."""
        return [(row.label, self.seed + k) for row in self.rows
                for k in range(self.trials_of(row))]

    def trials_of(self, row: Row) -> int:
        """Trials of a row: the spec's, or the thesis' own count for a named reproduction."""
        return int(row.thesis.get('n', self.trials)) if self.name.startswith('thesis:') \
            else self.trials

    def to_dict(self) -> dict:
        """Return a YAML-ready form (what spec.yaml holds)."""
        return {'name': self.name, 'task': self.task, 'trials': self.trials,
                'seed': self.seed, 'through': self.through, 'timeout_s': self.timeout_s,
                'rows': [{'label': r.label, 'values': dict(r.values),
                          **({'thesis': dict(r.thesis)} if r.thesis else {})}
                         for r in self.rows]}

    @classmethod
    def from_dict(cls, data: dict) -> 'CampaignSpec':
        """Build from a spec file's mapping: `rows` listed, or `grid` (x `set`)."""
        if not isinstance(data, dict) or 'task' not in data:
            raise CampaignError('a campaign spec needs at least `task`')
        fixed = dict(data.get('set') or {})
        if data.get('rows'):
            rows = tuple(Row(label=str(r.get('label') or label_of(r.get('values', {}))),
                             values=dict(fixed, **(r.get('values') or {})),
                             thesis=dict(r.get('thesis') or {}))
                         for r in data['rows'])
        else:
            rows = grid_rows(dict(data.get('grid') or {}), fixed)
        return cls(task=str(data['task']), rows=rows, trials=int(data.get('trials', 10)),
                   seed=int(data.get('seed', 0)), through=str(data.get('through', 'offline')),
                   name=str(data.get('name', '')),
                   timeout_s=float(data.get('timeout_s', 900.0)))


def label_of(values: dict) -> str:
    """Return a row's label from its values, e.g. 'controller=nac, rcc=compliant'."""
    return ', '.join(f'{k}={_text(v)}' for k, v in values.items()) or 'default'


def _text(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def grid_rows(grid: dict, fixed: dict) -> tuple:
    """Rows of every combination of the grid's values (in order), each with the fixed ones."""
    names = list(grid)
    for name in names:
        if not isinstance(grid[name], (list, tuple)) or not grid[name]:
            raise CampaignError(f'grid {name} needs a list of values')
    rows = []
    for combination in itertools.product(*(grid[name] for name in names)):
        values = dict(zip(names, combination))
        rows.append(Row(label_of(values), dict(fixed, **values)))
    return tuple(rows)


def parse_value(text: str):
    """Return a command-line value: JSON when it parses (numbers, true, lists), else the text."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_grid(items: list) -> dict:
    """{name: [values]} of --grid NAME=V1,V2 items."""
    grid = {}
    for item in items or []:
        name, sep, values = item.partition('=')
        if not sep or not name or not values:
            raise CampaignError(f"--grid needs NAME=V1,V2,..., got '{item}'")
        grid[name] = [parse_value(v) for v in values.split(',')]
    return grid


def parse_sets(items: list) -> dict:
    """{name: value} of --set NAME=VALUE items."""
    values = {}
    for item in items or []:
        name, sep, text = item.partition('=')
        if not sep or not name:
            raise CampaignError(f"--set needs NAME=VALUE, got '{item}'")
        values[name] = parse_value(text)
    return values


def validate(spec: CampaignSpec) -> None:
    """Refuse the campaign before any trial runs: task, names, values, counts."""
    from assembly_rigs.trial import validate as validate_values
    if spec.task not in registry.names():
        raise CampaignError(f"unknown task '{spec.task}'; registered: "
                            f"{', '.join(registry.names())}")
    if spec.through not in THROUGH:
        raise CampaignError(f"through must be one of {', '.join(THROUGH)}; got "
                            f"'{spec.through}'")
    if spec.trials < 1 or spec.seed < 0:
        raise CampaignError('a campaign needs trials >= 1 and seed >= 0')
    if not spec.rows:
        raise CampaignError('a campaign needs at least one row')
    labels = [row.label for row in spec.rows]
    if len(set(labels)) != len(labels):
        raise CampaignError(f'rows must have distinct labels: {labels}')
    for row in spec.rows:
        try:
            validate_values(spec.task, row.values)
        except ParamError as error:
            raise CampaignError(f"row '{row.label}': {error}") from None


# --- one trial ----------------------------------------------------------------------------
def run_trial(task: str, values: dict, seed: int, through: str = 'offline',
              timeout_s: float = 900.0) -> dict:
    """Run one trial: (task, values, seed) -> result JSON (outcome 'error' if it raised).

    Offline: the closed loop (assembly_rigs.trial); graph: a real node graph in its own ROS
    domain (assembly_rigs.demo.run_graph_trial), a process per node, or with graph-single
    every node in one process. Both engines call exactly this.
    """
    start = time.monotonic()
    try:
        if through in ('graph', 'graph-single'):
            from assembly_rigs.demo import run_graph_trial
            result = run_graph_trial(task, seed, values, timeout_s=timeout_s,
                                     single_process=through == 'graph-single')
        else:
            from assembly_rigs.trial import run_offline
            result, _ = run_offline(task, seed, values)
    except Exception as error:                     # noqa: B902 - recorded, the campaign goes on
        result = {'task': task, 'seed': seed, 'success': False, 'outcome': 'error',
                  'reason': f'{type(error).__name__}: {error}', 'figures': {},
                  'total_time_s': None}
    result.setdefault('wall_time_s', round(time.monotonic() - start, 2))
    return result


def _trial_job(job: tuple) -> tuple:
    label, task, values, seed, through, timeout_s = job
    return label, seed, run_trial(task, values, seed, through, timeout_s)


def _ignore_sigint() -> None:
    """Worker set-up: Ctrl-C is the driver's; SIGTERM (the driver's stop) kills at once.

    Forked workers inherit the driver's handlers, which only note a stop: without resetting
    SIGTERM a running trial would ignore the driver's terminate() and finish first. Workers
    start with SIGINT blocked (_sigint_held): released here, once it is ignored.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the driver stops workers itself
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def _sigint_held():
    """Block SIGINT in this thread while it starts workers; a Ctrl-C meanwhile waits.

    A new process inherits the mask, a spawned one too: a Ctrl-C in its first half second
    (the interpreter and the imports, before _ignore_sigint) would print a
    KeyboardInterrupt. The driver's own Ctrl-C is only delayed, not lost.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


# --- the campaign folder ------------------------------------------------------------------
def load_results(folder: Path) -> list:
    """Return the trial records of a campaign folder (a torn last line is skipped)."""
    path = Path(folder) / RESULTS
    if not path.is_file():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def append_result(folder: Path, record: dict) -> None:
    """Append one finished trial (one line, flushed and synced)."""
    with open(Path(folder) / RESULTS, 'a') as f:
        f.write(json.dumps(record) + '\n')
        f.flush()
        os.fsync(f.fileno())


def provenance() -> dict:
    """Return the package version and the git revision of the source tree (when there is one)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        package = version('force_guided_assembly')
    except PackageNotFoundError:
        package = 'unknown'
    source = Path(__file__).resolve().parents[1]
    try:
        revision = subprocess.run(['git', '-C', str(source), 'rev-parse', 'HEAD'],
                                  capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        revision = ''
    return {'package_version': package, 'git_revision': revision or 'unknown'}


def write_spec(folder: Path, spec: CampaignSpec, engine: str) -> None:
    """spec.yaml: the spec, the engine, the package version and git revision."""
    data = dict(spec.to_dict(), engine=engine, **provenance())
    existing = Path(folder) / 'spec.yaml'
    if existing.is_file():
        old = yaml.safe_load(existing.read_text()) or {}
        if {k: old.get(k) for k in ('task', 'rows', 'seed', 'trials', 'through')} != \
                {k: data[k] for k in ('task', 'rows', 'seed', 'trials', 'through')}:
            raise CampaignError(f'{folder} holds another campaign (spec.yaml differs); '
                                'use another --out')
    existing.write_text(yaml.safe_dump(data, sort_keys=False))


def read_spec(folder: Path) -> CampaignSpec:
    """Return the spec a campaign folder was run with."""
    path = Path(folder) / 'spec.yaml'
    if not path.is_file():
        raise CampaignError(f'{folder} is not a campaign folder (no spec.yaml)')
    return CampaignSpec.from_dict(yaml.safe_load(path.read_text()))


# --- running ----------------------------------------------------------------------------------
class Progress:
    """A tqdm bar with the count, the successes so far and an ETA (plain lines without tqdm)."""

    def __init__(self, total: int, done: int, successes: int, enabled: bool) -> None:
        self.successes = successes
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=done, unit='trial', dynamic_ncols=True,
                            file=sys.stderr)
            self.bar.set_postfix_str(f'{successes} succeeded')

    def update(self, result: dict) -> None:
        """One more trial finished."""
        self.successes += bool(result.get('success'))
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f'{self.successes} succeeded')

    def close(self) -> None:
        """Finish the bar."""
        if self.bar is not None:
            self.bar.close()


def run_campaign(spec: CampaignSpec, folder, *, engine: str = 'local', workers: int = None,
                 ray_address: str = None, progress: bool = True) -> dict:
    """Run the trials not yet in folder; return {'done', 'ran', 'interrupted'}.

    Ctrl-C (SIGINT) or SIGTERM stops cleanly: no new trial starts, running ones are stopped,
    every finished one is in results.jsonl, and running the campaign again resumes. From the
    first line: a Ctrl-C during the checks (which import the task's modules) or while the
    folder is written only stops the campaign before its first trial.
    """
    stop = []
    previous = {s: signal.signal(s, lambda signum, frame: stop.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        validate(spec)
        if engine not in ENGINES:
            raise CampaignError(f"engine must be one of {', '.join(ENGINES)}; got '{engine}'")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_spec(folder, spec, engine)
        done = {(r['row'], r['seed']) for r in load_results(folder)}
        rows = {row.label: row for row in spec.rows}
        todo = [(label, spec.task, rows[label].values, seed, spec.through, spec.timeout_s)
                for label, seed in spec.keys() if (label, seed) not in done]
        succeeded = sum(r['result'].get('success', False) for r in load_results(folder))
        ran = 0
        bar = Progress(len(spec.keys()), len(spec.keys()) - len(todo), succeeded,
                       progress and not stop)
        try:
            run = _run_ray if engine == 'ray' else _run_local
            for label, seed, result in run(todo if not stop else [],
                                           workers or os.cpu_count() or 1, ray_address, stop):
                append_result(folder, {'row': label, 'seed': seed,
                                       'values': rows[label].values, 'result': result})
                bar.update(result)
                ran += 1
        finally:
            bar.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return {'done': len(spec.keys()) - len(todo) + ran, 'total': len(spec.keys()),
            'ran': ran, 'interrupted': bool(stop)}


def _run_local(todo: list, workers: int, ray_address, stop: list):
    """Yield (label, seed, result) from a process pool as trials finish."""
    if not todo:
        return
    # A graph trial's worker starts rclpy: forked from a driver whose process used rclpy (a
    # test, a notebook), it would inherit the middleware's state and hang in rclpy.init, so
    # those workers start fresh. Offline trials fork (quicker).
    method = 'fork' if all(job[4] == 'offline' for job in todo) else 'spawn'
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), initializer=_ignore_sigint,
                               mp_context=multiprocessing.get_context(method))
    pending = {}
    queue = list(todo)
    try:
        while (queue or pending) and not stop:
            while queue and len(pending) < workers * 2:
                job = queue.pop(0)
                with _sigint_held():             # submit() may start a worker
                    pending[pool.submit(_trial_job, job)] = job
            finished, _ = wait(list(pending), timeout=0.2, return_when=FIRST_COMPLETED)
            for future in finished:
                job = pending.pop(future)
                try:
                    yield future.result()
                except Exception as error:         # noqa: B902 - a worker died: record it
                    yield job[0], job[3], {'task': job[1], 'seed': job[3], 'success': False,
                                           'outcome': 'error', 'figures': {},
                                           'reason': f'{type(error).__name__}: {error}'}
    finally:
        if stop or pending:
            for process in list(getattr(pool, '_processes', {}).values()):
                process.terminate()              # running trials are not recorded
        pool.shutdown(wait=True, cancel_futures=True)


def _run_ray(todo: list, workers: int, ray_address, stop: list):
    """Yield (label, seed, result) from Ray tasks (a local instance unless an address)."""
    if not todo:
        return
    import ray
    env = {k: v for k, v in os.environ.items()
           if k in (registry.PLUGINS_ENV, 'AMENT_PREFIX_PATH', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    started_here = not ray.is_initialized()
    if started_here:
        options = {'address': ray_address} if ray_address else {'num_cpus': workers}
        ray.init(include_dashboard=False, log_to_driver=False, logging_level='ERROR',
                 runtime_env={'env_vars': env}, **options)
    remote = ray.remote(num_cpus=1, max_retries=0)(_trial_job)
    refs = {remote.remote(job): job for job in todo}
    try:
        while refs and not stop:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.2)
            for ref in ready:
                job = refs.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as error:         # noqa: B902 - a worker died: record it
                    yield job[0], job[3], {'task': job[1], 'seed': job[3], 'success': False,
                                           'outcome': 'error', 'figures': {},
                                           'reason': f'{type(error).__name__}: {error}'}
    finally:
        for ref in refs:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()


# --- the report -----------------------------------------------------------------------------
def time_of(task: str, result: dict):
    """Return the row time of a result: the assembly's table figure, else the total time."""
    try:
        name = registry.assembly(task).table_time
    except registry.RegistryError:
        name = 'total_time_s'
    value = result.get('figures', {}).get(name, result.get(name))
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


def summarise(spec: CampaignSpec, records: list) -> list:
    """Per row: trials, successes, mean / sd / max of the time of the successes, peak force."""
    rows = []
    for row in spec.rows:
        results = [r['result'] for r in records if r['row'] == row.label]
        times = [time_of(spec.task, r) for r in results if r.get('success')]
        times = [t for t in times if t is not None]
        peaks = [r.get('figures', {}).get('peak_force_n') for r in results]
        peaks = [p for p in peaks if isinstance(p, (int, float))]
        outcomes = {}
        for r in results:
            outcomes[r.get('outcome')] = outcomes.get(r.get('outcome'), 0) + 1
        rows.append({'row': row.label, 'trials': len(results),
                     'planned': spec.trials_of(row),
                     'successes': sum(bool(r.get('success')) for r in results),
                     'mean_s': round(statistics.mean(times), 2) if times else None,
                     'sd_s': round(statistics.stdev(times), 2) if len(times) > 1 else None,
                     'max_s': round(max(times), 2) if times else None,
                     'peak_force_mean_n': round(statistics.mean(peaks), 1) if peaks else None,
                     'outcomes': outcomes, 'thesis': dict(row.thesis)})
    return rows


def _thesis_text(thesis: dict) -> str:
    if not thesis:
        return ''
    parts = []
    if thesis.get('successes'):
        parts.append(str(thesis['successes']))
    if thesis.get('mean_s') is not None:
        parts.append(f"{thesis['mean_s']:g} +- {thesis['sd_s']:g} s"
                     if thesis.get('sd_s') is not None else f"{thesis['mean_s']:g} s")
    return ', '.join(parts) or str(thesis.get('text', ''))


def markdown_table(spec: CampaignSpec, summary: list) -> str:
    """Return the thesis' table layout: a row per variant, ours beside the thesis'."""
    seeds = f'seeds {spec.seed}..{spec.seed + max(spec.trials_of(r) for r in spec.rows) - 1}'
    lines = [f'### {spec.name or spec.task}: {spec.task}, {seeds}, {spec.through}', '',
             '| variant | successes | time mean +- sd (s) | max (s) | peak force (N) | '
             'thesis |', '|---|---|---|---|---|---|']
    for row in summary:
        mean = f"{row['mean_s']:.2f} +- {row['sd_s'] or 0.0:.2f}" if row['mean_s'] is not None \
            else '-'
        others = {k: v for k, v in row['outcomes'].items() if k != 'assembled'}
        fails = ' (' + ', '.join(f'{v} {k}' for k, v in others.items()) + ')' if others else ''
        lines.append(f"| {row['row']} | {row['successes']}/{row['trials']}{fails} | {mean} | "
                     f"{row['max_s'] if row['max_s'] is not None else '-'} | "
                     f"{row['peak_force_mean_n'] if row['peak_force_mean_n'] is not None else '-'}"
                     f" | {_thesis_text(row['thesis'])} |")
    return '\n'.join(lines) + '\n'


def write_csv(folder: Path, spec: CampaignSpec, records: list) -> Path:
    """results.csv: one line per trial."""
    import csv
    names = sorted({k for r in records for k in r['values']})
    path = Path(folder) / 'results.csv'
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        columns = ['outcome', 'success', 'time_s', 'total_time_s', 'peak_force_n',
                   'wall_time_s', 'reason']
        writer.writerow(['row', 'seed'] + names + columns)
        for r in records:
            result = r['result']
            writer.writerow([r['row'], r['seed']] + [r['values'].get(n, '') for n in names]
                            + [result.get('outcome'), result.get('success'),
                               time_of(spec.task, result), result.get('total_time_s'),
                               result.get('figures', {}).get('peak_force_n'),
                               result.get('wall_time_s'), result.get('reason', '')])
    return path


def write_boxplot(folder: Path, spec: CampaignSpec, records: list) -> Path:
    """boxplot.png: the time of the successful trials per row."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    data, labels = [], []
    for row in spec.rows:
        times = [time_of(spec.task, r['result']) for r in records
                 if r['row'] == row.label and r['result'].get('success')]
        data.append([t for t in times if t is not None] or [float('nan')])
        labels.append(row.label.replace(', ', '\n'))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.8 * len(labels)), 4.0))
    ax.boxplot(data)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
    ax.set_ylabel('time (s, sim)')
    ax.set_title(f'{spec.name or spec.task}: time per variant', fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(folder) / 'boxplot.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report(folder) -> str:
    """Rebuild results.csv, table.md and boxplot.png from results.jsonl; return the table."""
    folder = Path(folder)
    spec = read_spec(folder)
    records = load_results(folder)
    summary = summarise(spec, records)
    table = markdown_table(spec, summary)
    (folder / 'table.md').write_text(table)
    write_csv(folder, spec, records)
    write_boxplot(folder, spec, records)
    (folder / 'summary.json').write_text(json.dumps(summary, indent=1))
    return table


# --- the thesis' tables -----------------------------------------------------------------------
def thesis_tables() -> dict:
    """Return the thesis' tables as campaigns (config/thesis_tables.yaml)."""
    from adept_common.resources import share_file
    return yaml.safe_load(share_file('config/thesis_tables.yaml').read_text())


def thesis_spec(name: str, *, seed: int = 0, trials: int = None,
                through: str = 'offline') -> CampaignSpec:
    """Return the spec of a named reproduction (trials: override the thesis' counts)."""
    tables = thesis_tables()
    if name not in tables:
        raise CampaignError(f"no reproduction '{name}'; known: {', '.join(tables)}")
    entry = tables[name]
    data = {'task': entry['task'], 'set': entry['set'], 'rows': entry['rows'],
            'seed': seed, 'through': through, 'trials': trials or 30,
            'name': f'thesis:{name}' if trials is None else name}
    return CampaignSpec.from_dict(data)


def thesis_list() -> str:
    """Return the named reproductions and whether their assembly exists yet."""
    known = registry.names()
    lines = [f"{'name':<20}{'task':<16}{'rows':>5} {'trials':>9}  available  about"]
    for name, entry in thesis_tables().items():
        trials = '/'.join(str(r['thesis']['n']) for r in entry['rows'])
        lines.append(f"{name:<20}{entry['task']:<16}{len(entry['rows']):>5} {trials:>9}  "
                     f"{'yes' if entry['task'] in known else 'no ':<9}  {entry['about']}")
    return '\n'.join(lines)


# --- the command ----------------------------------------------------------------------------
def default_folder(task: str) -> Path:
    """campaigns/<task>_<time>."""
    return Path('campaigns') / f"{task}_{time.strftime('%Y%m%d-%H%M%S')}"


def _engine_args(p) -> None:
    p.add_argument('--engine', choices=ENGINES, default='local',
                   help='local: a process pool (default); ray: Ray tasks')
    p.add_argument('--workers', type=int, help='local workers / Ray CPUs (default: cores)')
    p.add_argument('--ray-address', help="an existing Ray cluster ('auto' or HOST:PORT); "
                   'default: a local instance started for the campaign')
    p.add_argument('--out', help='campaign folder (default campaigns/<task>_<time>)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def _finish(spec: CampaignSpec, folder: Path, outcome: dict) -> int:
    table = report(folder)
    print(table)
    print(f'campaign folder: {folder} ({outcome["done"]} of {outcome["total"]} trials)')
    if outcome['interrupted']:
        print(f'interrupted: run `campaign resume {folder}` to finish it')
        return 130
    return 0


def main(argv=None) -> None:
    """Entry point of the campaign executable."""
    parser = argparse.ArgumentParser(prog='campaign', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('run', help='run a campaign from a spec file or options')
    p.add_argument('spec', nargs='?', help='a YAML spec (task, trials, seed, set, grid|rows)')
    p.add_argument('--task', help=f"registered assembly ({', '.join(registry.names())})")
    p.add_argument('--grid', action='append', metavar='NAME=V1,V2',
                   help='a <task>.* parameter (no prefix) and its values; grids multiply')
    p.add_argument('--set', action='append', metavar='NAME=VALUE', help='a fixed value')
    p.add_argument('--trials', type=int, default=10)
    p.add_argument('--seed', type=int, default=0, help='first seed (default 0)')
    p.add_argument('--through', choices=THROUGH, default='offline', help=THROUGH_HELP)
    _engine_args(p)
    p = sub.add_parser('resume', help='finish an interrupted campaign folder')
    p.add_argument('folder')
    _engine_args(p)
    p = sub.add_parser('report', help='rebuild the CSV, table and box plot of a folder')
    p.add_argument('folder')
    p = sub.add_parser('thesis', help="run a thesis table's rows with its trial counts")
    p.add_argument('name', nargs='?', help='a table of `campaign thesis --list`')
    p.add_argument('--list', action='store_true', help='the reproductions and their state')
    p.add_argument('--trials', type=int, help="trials per row instead of the thesis' counts")
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--through', choices=THROUGH, default='offline', help=THROUGH_HELP)
    _engine_args(p)
    args = parser.parse_args(argv)
    try:
        if args.command == 'report':
            print(report(args.folder))
            sys.exit(0)
        if args.command == 'thesis':
            if args.list or not args.name:
                print(thesis_list())
                sys.exit(0)
            spec = thesis_spec(args.name, seed=args.seed, trials=args.trials,
                               through=args.through)
        elif args.command == 'resume':
            spec = read_spec(args.folder)
            args.out = args.folder
        elif args.spec:
            data = yaml.safe_load(Path(args.spec).read_text())
            spec = CampaignSpec.from_dict(data)
        else:
            if not args.task:
                raise CampaignError('campaign run needs a spec file or --task')
            spec = CampaignSpec(task=args.task, trials=args.trials, seed=args.seed,
                                through=args.through,
                                rows=grid_rows(parse_grid(args.grid), parse_sets(args.set)))
        folder = Path(args.out) if args.out else default_folder(spec.task)
        outcome = run_campaign(spec, folder, engine=args.engine, workers=args.workers,
                               ray_address=args.ray_address, progress=not args.no_progress)
        sys.exit(_finish(spec, folder, outcome))
    except (CampaignError, yaml.YAMLError, OSError) as error:
        print(f'campaign: {error}', file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:       # before run_campaign handles Ctrl-C: nothing ran yet
        print('campaign: interrupted before any trial started', file=sys.stderr)
        sys.exit(130)


if __name__ == '__main__':
    main()
