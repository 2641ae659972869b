"""Property-based bad-input tests through the `vom` command (hypothesis): malformed scenario,
occupant and sweep files and `--set` items, generated from the shipped files' schemas
(tests/malformed.py), each refused with a non-zero exit, a message naming the key, no traceback
and nothing left on disk. 4 x 60 = 240 generated inputs per run; scripts/fault_corpus.py runs
the whole enumerated corpus."""

from __future__ import annotations

import math

import malformed
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

EXAMPLES = 60
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Values that are wrong wherever a value of the shipped files goes.
JUNK = st.one_of(
    st.dictionaries(st.sampled_from(["a", "value", "x"]), st.integers(), min_size=1, max_size=2),
    st.lists(st.dictionaries(st.just("k"), st.integers(), min_size=1), min_size=1, max_size=2),
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.sampled_from(["2 furlong*kg**3", "nan m", "inf s", "1e999 kg", "seven", "", "  "]),
)


def _check(case: malformed.Case) -> None:
    verdict, out = malformed.judge(case)
    assert verdict == "clear", (case.label, verdict, out)


def _mutated(kind: str, base, files, args):
    """A strategy of Cases: one leaf of `base` (a document maker) replaced by a schema-derived
    mutation or by junk."""
    paths = [(p, v) for p, v in malformed.leaves(base()) if p[0] not in malformed.SHORT]

    @st.composite
    def make(draw):
        path, value = draw(st.sampled_from(paths))
        choices = malformed.mutations(path, value)
        if malformed.key_name(path) not in malformed.FREE_TEXT | malformed.BOOL_KEYS:
            what, bad = draw(st.one_of(st.sampled_from(choices),
                                       JUNK.map(lambda j: ("junk", j))))
        else:
            what, bad = draw(st.sampled_from(choices))
        doc = base()
        malformed.set_at(doc, path, bad)
        return malformed.Case(kind, what, malformed.key_name(path), files(doc), args)

    return make()


@SETTINGS
@given(_mutated("scenario", malformed.side_doc, lambda d: {"scn.toml": malformed.dump(d)},
                ["run", "scn.toml"]))
def test_malformed_scenario_files(case):
    _check(case)


@SETTINGS
@given(_mutated("occupant", malformed.occupant_doc, malformed.occupant_files,
                ["run", "scn.toml"]))
def test_malformed_occupant_files(case):
    _check(case)


@SETTINGS
@given(_mutated("sweep", malformed.sweep_doc, lambda d: {"sw.toml": malformed.dump(d)},
                ["sweep", "sw.toml"]))
def test_malformed_sweep_files(case):
    _check(case)


@SETTINGS
@given(st.sampled_from(malformed.set_cases()))
def test_malformed_set_items(case):
    _check(case)


@SETTINGS
@given(_mutated("vehicle", malformed.vehicle_doc, malformed.vehicle_files, ["run", "scn.toml"]))
def test_malformed_vehicle_files(case):
    _check(case)


def test_the_corpus_is_large_enough():
    cases = malformed.all_cases()
    assert len(cases) >= 300
    assert {c.kind for c in cases} == {"scenario", "occupant", "sweep", "set", "vehicle"}
