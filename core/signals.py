"""Signal handlers for the duration of a block (the command line's SIGTERM, training's
deferred stop); only in the main thread, where Python runs them."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from types import FrameType
from typing import Any

Handler = Callable[[int, FrameType | None], Any]


@contextlib.contextmanager
def handling(handlers: Mapping[signal.Signals, Handler]) -> Iterator[bool]:
    """Install ``handlers`` while the block runs and restore the ones before afterwards
    (``SIG_DFL`` where the one before was not set from Python). Outside the main thread
    nothing is installed; the block gets whether they were."""
    if threading.current_thread() is not threading.main_thread():
        yield False
        return
    before = {signum: signal.signal(signum, handler) for signum, handler in handlers.items()}
    try:
        yield True
    finally:
        for signum, handler in before.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
