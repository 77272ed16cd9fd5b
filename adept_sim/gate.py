"""The simulator's command gate (pure): which effort each step applies, and the safe stop.

Lockstep: the command stamped with the current step is fresh and lets the world advance; an
older one is late (the answer to a step taken after a miss), a newer one is refused. A step
without a fresh command holds the last valid one for at most hold_steps steps, then the
safe stop (zero effort, joints braked) until fresh commands come back. Realtime: the same
hold and safe stop, with whatever command arrived last.
"""

import numpy as np

LOCKSTEP, REALTIME = 'lockstep', 'realtime'
CLOCK_MODES = (LOCKSTEP, REALTIME)


class CommandGate:
    """Held command, freshness, miss and late counts, safe stop."""

    def __init__(self, *, hold_steps: int, clock_mode: str = LOCKSTEP) -> None:
        if clock_mode not in CLOCK_MODES:
            raise ValueError(f"clock_mode must be one of {', '.join(CLOCK_MODES)}; got "
                             f"'{clock_mode}'")
        self.hold_steps = int(hold_steps)
        self.clock_mode = clock_mode
        self.held = np.zeros(4)          # last valid command
        self.fresh = False               # a valid command arrived for the current step
        self.controller_seen = False
        self.held_steps = 0              # consecutive steps without a fresh command
        self.safe_stop = False
        self.misses = 0
        self.late = 0
        self.rejected = 0

    def offer(self, stamp_ns: int, now_ns: int, command: np.ndarray) -> str:
        """Take a valid command; return 'fresh', 'late' or 'ahead' (refused, counted)."""
        self.controller_seen = True
        if self.clock_mode == LOCKSTEP:
            if stamp_ns < now_ns:
                self.late += 1
                return 'late'
            if stamp_ns > now_ns:
                self.rejected += 1
                return 'ahead'
        self.held = np.array(command, dtype=float)
        self.fresh = True
        return 'fresh'

    def reject(self) -> int:
        """Count a malformed or non-finite command; return the count."""
        self.rejected += 1
        return self.rejected

    def miss(self) -> None:
        """Lockstep: no command within the timeout (counted; the step goes on held)."""
        self.misses += 1

    def realtime_tick(self) -> None:
        """Realtime: a step is due; without a fresh command it counts as late."""
        if not self.fresh and self.controller_seen:
            self.late += 1

    def take(self) -> tuple:
        """Return (command for this step, 'stop' | 'release' | None) and consume freshness."""
        change = None
        if self.fresh:
            self.held_steps = 0
            if self.safe_stop:
                self.safe_stop = False
                change = 'release'
        else:
            self.held_steps += 1
            if self.held_steps > self.hold_steps and not self.safe_stop:
                self.safe_stop = True
                change = 'stop'
        self.fresh = False
        return (np.zeros(4) if self.safe_stop else self.held), change

    def reset(self) -> None:
        """Forget the held command and the safe stop after a world reset; keep the counts."""
        self.held = np.zeros(4)
        self.fresh = False
        self.safe_stop = False
        self.held_steps = 0
