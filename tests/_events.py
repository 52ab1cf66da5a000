"""Waiting for an event in a test: a condition polled up to a deadline that only bounds a hang."""

from __future__ import annotations

import time
from collections.abc import Callable

#: Seconds a test waits for the event it checks before it fails: a hang, not a slow machine
#: (on a loaded 2-core machine a pool's or a cluster's processes take seconds to start and end).
DEADLINE_S = 60.0


def wait_until(cond: Callable[[], bool], timeout: float = DEADLINE_S) -> bool:
    """True as soon as ``cond()`` is, polled every 50 ms; its last value at the deadline."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return cond()
