"""Lockstep input synchronisation: act on step k once every input of step k is in (pure)."""

from typing import Callable, Optional


class StampSync:
    """Fire once per stamp when every input has delivered a message of that stamp.

    Lockstep determinism: a node that needs several topics of step k waits for all of them,
    whatever order they arrive in. When the producer offers step k again (it got no answer,
    e.g. the next node was not discovered yet), every input re-delivers stamp k and `repeat`
    is called instead: the node re-sends its answer without computing it again, so its state
    does not depend on how often a step was offered.
    """

    def __init__(self, names: tuple, callback: Callable[[int, dict], None],
                 repeat: Callable[[], None] = None) -> None:
        self.names = tuple(names)
        self.callback = callback
        self.repeat = repeat
        self.latest = {}
        self.fresh = set()
        self.last_fired_ns: Optional[int] = None

    def put(self, name: str, stamp_ns: int, message) -> None:
        """Store a message; fire (or repeat) when all inputs share its stamp."""
        self.latest[name] = (stamp_ns, message)
        self.fresh.add(name)
        if len(self.latest) < len(self.names):
            return
        for stamp, _ in self.latest.values():      # a loop, not any() over a generator:
            if stamp != stamp_ns:                   # the one-process graph puts 6 per step
                return
        if stamp_ns != self.last_fired_ns:
            self.last_fired_ns = stamp_ns
            self.fresh.clear()
            self.callback(stamp_ns, {k: m for k, (_, m) in self.latest.items()})
        elif len(self.fresh) == len(self.names):
            self.fresh.clear()
            if self.repeat is not None:
                self.repeat()
