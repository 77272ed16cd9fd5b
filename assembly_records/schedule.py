"""The player's schedule (pure): when each message and each /clock tick is due, in wall time.

A message logged at log_ns is due at wall0 + (log_ns - bag0) / rate. Pausing holds the
schedule (wall0 moves by the paused time); play_next re-bases it on the next message; /clock
ticks come every clock_period_ns of bag time and are due on the same scale.
"""

from adept_common.timebase import NANOSECONDS as NS


class PlaybackSchedule:
    """Wall-clock due times of a bag played from bag0_ns at a rate."""

    def __init__(self, *, rate: float, bag0_ns: int, wall0: float,
                 clock_period_ns: int = 10_000_000) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be positive, got {rate}')
        if clock_period_ns <= 0:
            raise ValueError('clock_period_ns must be positive')
        self.rate = float(rate)
        self.bag0_ns = int(bag0_ns)
        self.wall0 = float(wall0)
        self.clock_period_ns = int(clock_period_ns)
        self.next_clock_ns = int(bag0_ns)

    def due(self, log_ns: int) -> float:
        """Wall time at which a message logged at log_ns is due."""
        return self.wall0 + (log_ns - self.bag0_ns) / NS / self.rate

    def hold(self, seconds: float) -> None:
        """Shift the schedule by a pause of `seconds`: everything after is due that much later."""
        self.wall0 += seconds

    def rebase(self, log_ns: int, wall_now: float) -> None:
        """Make the message logged at log_ns due now (play_next while paused)."""
        self.wall0 = wall_now - (log_ns - self.bag0_ns) / NS / self.rate

    def next_clock_due(self) -> float:
        """Wall time of the next /clock tick."""
        return self.due(self.next_clock_ns)

    def clocks_until(self, log_ns: int, wall_now: float = None) -> list:
        """Pop the /clock stamps at or before log_ns (and, if wall_now, already due)."""
        ticks = []
        while self.next_clock_ns <= log_ns and (wall_now is None
                                                or self.due(self.next_clock_ns) <= wall_now):
            ticks.append(self.next_clock_ns)
            self.next_clock_ns += self.clock_period_ns
        return ticks
