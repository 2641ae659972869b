"""Bounded, thread-safe memos of pure functions, keyed by their inputs: the set-up steps that
a sweep's or a calibration's cases repeat with the same inputs (a rest solve, a measured
motion, a compiled model of the same structure, an integrated excitation).

`Kept(size)` holds the last `size` values by a bytes key (least recently used out);
`kept.get(key, make)` returns the value kept for `key`, or makes, keeps and returns it. Two
threads that miss the same key at once both make it (the second is kept): makers are pure.
The key is the caller's: the pickle of everything the value depends on (`inputs_key`), and
nothing that it does not, which is what lets cases that differ elsewhere share it. A caller
whose value is mutable hands out a copy (`copy=`), so no caller sees another's changes.
"""

from __future__ import annotations

import pickle
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any


def inputs_key(*parts: Any) -> bytes:
    """The key of a memo's inputs: their pickle (equal inputs, equal bytes: numbers, strings,
    numpy arrays, dataclasses of them)."""
    return pickle.dumps(parts)


class Kept:
    """The last `size` values of a pure function by their keys; `copy` (e.g. copy.deepcopy)
    is applied to what is kept and to what is handed out, for mutable values."""

    def __init__(self, size: int, copy: Callable[[Any], Any] | None = None):
        if size < 1:
            raise ValueError(f"Kept: size = {size!r}: allowed range is >= 1")
        self.size = int(size)
        self.copy = copy
        self._values: OrderedDict[bytes, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: bytes, make: Callable[[], Any]) -> Any:
        with self._lock:
            found = key in self._values
            if found:
                value = self._values[key]
                self._values.move_to_end(key)
        if not found:
            value = make()
            stored = self.copy(value) if self.copy else value
            with self._lock:
                self._values[key] = stored
                self._values.move_to_end(key)
                while len(self._values) > self.size:
                    self._values.popitem(last=False)
            return value
        return self.copy(value) if self.copy else value

    def clear(self) -> None:
        with self._lock:
            self._values.clear()

    def __len__(self) -> int:
        return len(self._values)
