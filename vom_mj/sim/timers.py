"""MuJoCo's profiling timers paused while vom-mj integrates.

The mujoco Python package installs a timer callback (the C global `mjcb_time`) so that
mjData.timer is filled in; every mj_forward then reads the clock about twenty times through
it, from C, even though `mujoco.get_mjcb_time()` says None. Nothing in vom-mj reads
mjData.timer, and those clock reads cost about 9% of an occupant evaluation (measured on the
200 ms `side` crash, auto steps: 71.5 against 78.9 ms; scripts/bench.py section 0 reports it).

`paused()` clears the callback for the length of a block and puts back what was there: around
the C stepper (adaptive.run_adaptive), the fixed-step loops of simulate and vehicle, and a
sweep's chunks (crash/sweep/engines.py, which had it first: ~12% of a 200 ms side rollout).
Blocks may nest and run in several threads at once (a sweep's threads, mujoco.rollout's): a
count under a lock, so the first to enter clears it and the last to leave restores it. The physics
does not depend on the timers (tests/test_timers.py: the same trajectory to the bit).

Where the library or the global cannot be found (another platform's file name, a future
mujoco without it) `paused()` does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from pathlib import Path

_lock = threading.Lock()
_depth = 0
_saved: int | None = None
_slot: ctypes.c_void_p | None = None
_looked = False


def _callback_slot() -> ctypes.c_void_p | None:
    """The C global mjcb_time of the libmujoco the mujoco package loaded (None if not found)."""
    global _slot, _looked
    if not _looked:
        _looked = True
        import mujoco

        for path in sorted(Path(mujoco.__file__).parent.glob("libmujoco.*")):
            try:
                _slot = ctypes.c_void_p.in_dll(ctypes.CDLL(str(path)), "mjcb_time")
                break
            except (OSError, ValueError):
                continue
    return _slot


def timer_callback() -> int | None:
    """The address mjcb_time holds now (None: no callback, or the global was not found)."""
    slot = _callback_slot()
    return None if slot is None else slot.value


@contextlib.contextmanager
def paused():
    """Run the block with MuJoCo's timer callback cleared (mjData.timer stays as it was)."""
    global _depth, _saved
    with _lock:
        slot = _callback_slot()
        if slot is not None:
            if _depth == 0:
                _saved = slot.value
                slot.value = None
            _depth += 1
    try:
        yield
    finally:
        if slot is not None:
            with _lock:
                _depth -= 1
                # put it back only if nobody set another callback meanwhile
                if _depth == 0 and slot.value is None:
                    slot.value = _saved
