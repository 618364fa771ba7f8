"""Progress of long steps the command line cannot split: a heartbeat line every few seconds.

`heartbeat` runs a step and, while it runs, reports ``<label>: <n> s`` through the command's
progress callable (one line each, so it reads the same on a terminal and in a log file), then
``<label>: done in <n> s``. Standard library only.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["HEARTBEAT_S", "heartbeat"]

#: Seconds between two heartbeat lines.
HEARTBEAT_S = 10.0


@contextmanager
def heartbeat(
    label: str, say: Callable[[str], None] | None, every_s: float = HEARTBEAT_S
) -> Iterator[None]:
    """Report ``label`` at the start, every ``every_s`` seconds while the block runs, and at
    its end; nothing if ``say`` is None.

    Parameters
    ----------
    label : str
        What the step does, in the user's terms.
    say : callable or None
        The command's progress printer (one line per call).
    every_s : float
        Interval between two lines, s.
    """
    if say is None:
        yield
        return
    start = time.monotonic()
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(every_s):
            say(f"{label}: {time.monotonic() - start:.0f} s")

    say(label)
    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
    say(f"{label}: done in {time.monotonic() - start:.0f} s")
