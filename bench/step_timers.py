"""Timers around the cores the offline loop and the graph share, for bench/step_profile.py.

install() wraps the shared cores' step functions (and pybullet's stepSimulation) with wall
timers and hooks the cyclic garbage collector; the assembly's window runs from
SupervisorCore.request_start to the first step after which the run has finished. report()
gives the means per sim step in that window. In a graph's process the bench installs it
from a sitecustomize module (install_from_env), which writes the report as JSON at exit.
"""

import atexit
import gc
import importlib
import json
import os
import time

# label -> (module, attribute path): the shared cores, physics inside the world's step.
TIMED = {
    'physics (stepSimulation)': ('pybullet', 'stepSimulation'),
    'AdeptWorld.step': ('adept_sim.world', 'AdeptWorld.step'),
    'ControllerCycle.step': ('adept_nac.cycle', 'ControllerCycle.step'),
    'SupervisorCore.step': ('assembly_supervisor.runner', 'SupervisorCore.step'),
    'FtProcessor.process': ('adept_sim.ft_processing', 'FtProcessor.process'),
}
# The cores whose sum is the shared work of a step (physics is inside AdeptWorld.step).
SHARED = ('AdeptWorld.step', 'ControllerCycle.step', 'SupervisorCore.step',
          'FtProcessor.process')
ENV = 'FGA_STEP_PROFILE'


class StepTimers:
    """Accumulated wall time per timed function within the assembly's window."""

    def __init__(self) -> None:
        self.spent = {label: 0.0 for label in TIMED}
        self.calls = {label: 0 for label in TIMED}
        self.window = None             # [start, end] perf_counter, end None while open
        self.gc = {generation: [0, 0.0, 0.0] for generation in range(3)}   # n, total, max
        self._gc_start = 0.0
        self.live_objects = None

    def open(self) -> None:
        """Start the window: forget what came before."""
        for label in TIMED:
            self.spent[label], self.calls[label] = 0.0, 0
        for generation in self.gc:
            self.gc[generation] = [0, 0.0, 0.0]
        self.window = [time.perf_counter(), None]

    def close(self) -> None:
        """End the window (the run finished)."""
        if self.window is not None and self.window[1] is None:
            self.window[1] = time.perf_counter()
            self.live_objects = len(gc.get_objects())

    @property
    def timing(self) -> bool:
        return self.window is not None and self.window[1] is None

    def on_gc(self, phase: str, info: dict) -> None:
        if phase == 'start':
            self._gc_start = time.perf_counter()
        elif self.timing:
            pause = time.perf_counter() - self._gc_start
            entry = self.gc[info['generation']]
            entry[0] += 1
            entry[1] += pause
            entry[2] = max(entry[2], pause)

    def report(self) -> dict:
        """Means per sim step (us) in the window, the collector's work, the heap's size."""
        if self.window is None or self.window[1] is None:
            return {'error': 'no finished assembly was timed'}
        steps = max(self.calls['AdeptWorld.step'], 1)
        wall = self.window[1] - self.window[0]
        per_step = {label: 1e6 * self.spent[label] / steps for label in TIMED}
        shared = sum(per_step[label] for label in SHARED)
        return {'steps': self.calls['AdeptWorld.step'], 'wall_s': round(wall, 3),
                'wall_us_per_step': round(1e6 * wall / steps, 1),
                'us_per_step': {k: round(v, 1) for k, v in per_step.items()},
                'shared_us_per_step': round(shared, 1),
                'rest_us_per_step': round(1e6 * wall / steps - shared, 1),
                'gc': {f'gen{g}': {'collections': n, 'total_ms': round(1e3 * total, 1),
                                   'max_ms': round(1e3 * longest, 1)}
                       for g, (n, total, longest) in self.gc.items()},
                'live_objects': self.live_objects}


def _wrap(timers: StepTimers, label: str, real):
    def timed(*args, **kwargs):
        if not timers.timing:
            return real(*args, **kwargs)
        start = time.perf_counter()
        try:
            return real(*args, **kwargs)
        finally:
            timers.spent[label] += time.perf_counter() - start
            timers.calls[label] += 1
    return timed


def install() -> StepTimers:
    """Wrap the shared cores of this process; return the timers."""
    timers = StepTimers()
    for label, (module_name, path) in TIMED.items():
        owner = importlib.import_module(module_name)
        *parents, name = path.split('.')
        for parent in parents:
            owner = getattr(owner, parent)
        setattr(owner, name, _wrap(timers, label, getattr(owner, name)))
    from assembly_supervisor.runner import SupervisorCore
    request_start, step = SupervisorCore.request_start, SupervisorCore.step

    def start_then_open(core, *args, **kwargs):
        actions = request_start(core, *args, **kwargs)
        timers.open()
        return actions

    def step_then_close(core, *args, **kwargs):
        actions = step(core, *args, **kwargs)
        if core.run is not None and core.run.finished:
            timers.close()
        return actions
    SupervisorCore.request_start = start_then_open
    SupervisorCore.step = step_then_close
    gc.callbacks.append(timers.on_gc)
    return timers


def install_from_env() -> None:
    """In a graph's process: install and write the report to $FGA_STEP_PROFILE at exit."""
    path = os.environ.get(ENV)
    if not path:
        return
    timers = install()

    def write() -> None:
        timers.close()
        with open(f'{path}.{os.getpid()}.json', 'w') as out:
            json.dump(timers.report(), out)
    atexit.register(write)
