"""vom_mj.occupant.kept: the bounded memos of the set-up steps sweeps repeat."""

from __future__ import annotations

import copy
import threading

import numpy as np
import pytest

from vom_mj.occupant.kept import Kept, inputs_key


def test_least_recently_used_goes_first_and_makers_run_once_a_key():
    kept, made = Kept(2), []

    def maker(v):
        return lambda: made.append(v) or v

    assert kept.get(b"a", maker(1)) == 1 and kept.get(b"b", maker(2)) == 2
    assert kept.get(b"a", maker(-1)) == 1          # kept: not made again; a is now the newest
    assert kept.get(b"c", maker(3)) == 3           # b, the least recently used, goes
    assert len(kept) == 2 and kept.get(b"a", maker(-1)) == 1
    assert kept.get(b"b", maker(4)) == 4           # made anew
    assert made == [1, 2, 3, 4]
    kept.clear()
    assert len(kept) == 0
    with pytest.raises(ValueError, match="size"):
        Kept(0)


def test_copies_keep_callers_apart_and_keys_follow_the_inputs():
    kept = Kept(4, copy=copy.deepcopy)
    first = kept.get(b"k", lambda: {"x": np.zeros(3)})
    first["x"][:] = 7.0                             # the caller's own copy
    assert not kept.get(b"k", lambda: None)["x"].any()
    a, b = np.array([1.0, 2.0]), np.array([1.0, 2.0])
    assert inputs_key(a, "s", 3) == inputs_key(b, "s", 3)
    assert inputs_key(a, "s", 3) != inputs_key(a + 1e-16 * 8, "s", 3)
    assert inputs_key(a, "s", 3) != inputs_key(a, "s", 3.0000001)


def test_threads_share_one_memo():
    kept, out = Kept(8), []

    def work(i):
        out.append(kept.get(inputs_key(i % 3), lambda: ("made", i % 3)))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(30)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(set(out)) == [("made", 0), ("made", 1), ("made", 2)] and len(kept) == 3
