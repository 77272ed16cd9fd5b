"""The recorder's policy (pure): which topics, when to split, how files are named, what time.

TopicSelection: all topics, a list, a regex, minus exclusions. SplitPolicy: a new file past a
size or a duration. Names: unique per run (time to the millisecond and a counter), per
assembly after task and seed. SimClock: the recording clock under use_sim_time.
"""

from dataclasses import dataclass
import os
import re
import time
from typing import Optional

from adept_common.timebase import seconds_to_ns


class PolicyError(ValueError):
    """A selection or split setting that cannot be used (with the reason)."""


@dataclass(frozen=True)
class TopicSelection:
    """Record every topic, or those listed or matching regex; never the excluded ones."""

    topics: frozenset = frozenset()
    regex: Optional[re.Pattern] = None
    exclude: frozenset = frozenset()
    exclude_regex: Optional[re.Pattern] = None

    @classmethod
    def create(cls, *, topics=(), regex: str = '', exclude=(), exclude_regex: str = ''
               ) -> 'TopicSelection':
        """Compile the patterns (PolicyError on a bad regex)."""
        patterns = []
        for name, text in (('regex', regex), ('exclude_regex', exclude_regex)):
            try:
                patterns.append(re.compile(text) if text else None)
            except re.error as error:
                raise PolicyError(f'{name}: bad regex ({error})') from None
        return cls(frozenset(topics or ()), patterns[0], frozenset(exclude or ()),
                   patterns[1])

    def selected(self, topic: str) -> bool:
        """Whether a topic is recorded under this selection."""
        if topic in self.exclude or (self.exclude_regex is not None
                                     and self.exclude_regex.search(topic)):
            return False
        if not self.topics and self.regex is None:
            return True
        return topic in self.topics or (self.regex is not None
                                        and self.regex.fullmatch(topic) is not None)


@dataclass(frozen=True)
class SplitPolicy:
    """Start a new file past size_mb or duration_s of recording-clock time (0: never)."""

    size_mb: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ('size_mb', 'duration_s'):
            if getattr(self, name) < 0:
                raise PolicyError(f'split_{name} must be >= 0')

    def due(self, bytes_written: int, first_ns: Optional[int], last_ns: Optional[int]) -> bool:
        """Whether the file written so far should be closed and a new one opened."""
        if self.size_mb > 0 and bytes_written > self.size_mb * 1e6:
            return True
        return self.duration_s > 0 and first_ns is not None \
            and last_ns - first_ns > seconds_to_ns(self.duration_s)


def unique_base(folder: str, name: str, *, now: float = None) -> str:
    """Return a file base name after `name` and the time (ms), not yet used in folder."""
    stamp = time.time() if now is None else now
    base = f"{name}_{time.strftime('%Y%m%d-%H%M%S', time.localtime(stamp))}" \
        f'.{int(stamp * 1000) % 1000:03d}'
    candidate, n = base, 1
    while os.path.exists(os.path.join(folder, f'{candidate}.mcap')):
        n += 1
        candidate = f'{base}-{n}'
    return candidate


def split_path(folder: str, base: str, index: int) -> str:
    """Path of split number index (0: the first file, no suffix)."""
    suffix = f'_{index}' if index else ''
    return os.path.join(folder, f'{base}{suffix}.mcap')


def assembly_file_name(result: dict) -> str:
    """Return the name of an assembly's file, from its start result: <task>_seed<seed>."""
    return f"{result.get('task') or 'assembly'}_seed{result.get('seed', 0)}"


class SimClock:
    """Recording clock under use_sim_time: /clock ticks, interpolated at the measured rate.

    /clock comes every few ms of sim time; between ticks, now() advances at the measured
    sim-per-wall rate, never past the next expected tick, never backwards.
    """

    def __init__(self, wall_clock=time.monotonic_ns) -> None:
        self.wall_clock = wall_clock
        self.sim_ns = None
        self.wall_ns = None
        self.rate = 1.0
        self.period_ns = 10_000_000
        self.last_ns = 0

    def tick(self, sim_ns: int) -> None:
        """Take one /clock value."""
        wall = self.wall_clock()
        if self.sim_ns is not None:
            d_sim, d_wall = sim_ns - self.sim_ns, wall - self.wall_ns
            if d_sim > 0 and d_wall > 0:
                self.rate = 0.8 * self.rate + 0.2 * (d_sim / d_wall)
                self.period_ns = d_sim
            elif d_sim < 0:                  # the simulator was reset
                self.last_ns = 0
        self.sim_ns, self.wall_ns = sim_ns, wall

    def now(self) -> int:
        """Return the current estimate of sim time (ns)."""
        if self.sim_ns is None:
            return 0
        estimate = self.sim_ns + int((self.wall_clock() - self.wall_ns) * self.rate)
        estimate = min(estimate, self.sim_ns + self.period_ns)
        self.last_ns = max(self.last_ns, estimate)
        return self.last_ns
