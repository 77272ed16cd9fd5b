"""Time conventions: sim time in integer nanoseconds, one conversion each way."""

NANOSECONDS = 1_000_000_000


def seconds_to_ns(seconds: float) -> int:
    """Integer nanoseconds of a time in seconds (rounded to the nearest)."""
    return int(round(float(seconds) * NANOSECONDS))


def ns_to_seconds(stamp_ns: int) -> float:
    """Seconds of a time in nanoseconds."""
    return stamp_ns / NANOSECONDS


def split_ns(stamp_ns: int) -> tuple:
    """Return (sec, nanosec) of a time in nanoseconds, as builtin_interfaces/Time holds it."""
    return divmod(int(stamp_ns), NANOSECONDS)
