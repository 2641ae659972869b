"""What the scenario library keeps between a sweep's cases, and by what: the oblique belt
lag by its numbers, the frontal excitation's kinematic steps by structure and posture, the
batch path's drive, forcing, tables and start by their inputs. Each kept value is the value a
cold computation gives, handed out as the caller's own copy; other inputs compute anew."""

from __future__ import annotations

import numpy as np

from vom_mj.crash import scenario as S


def test_belt_lags_are_kept_by_their_numbers():
    """responses.belt_lag hands out the integrated torso yaw it made for the same numbers
    (the callables, which are pure functions of t) and integrates anew for others; a kept
    one gives the numbers of a fresh integration."""
    from vom_mj.crash.scenario import responses

    args = (120.0, 0.06, -4.24, 12.0, 1.0, 0.25)
    torso, car = responses.belt_lag(*args)
    again, _ = responses.belt_lag(*[float(a) for a in args])
    other, _ = responses.belt_lag(*args[:4], 0.7, args[5])
    assert again is torso and other is not torso
    psi_c, rate_c, _, t_max = car
    fresh = S._segments(lambda t, y, yd: 144.0 * (psi_c(t) - y) + 24.0 * (rate_c(t) - yd),
                        [0.06, t_max], 0.25)
    t = np.linspace(0.0, 0.25, 501)
    for k in range(3):
        np.testing.assert_array_equal(torso[k](t), fresh[k](t))
    assert np.abs(other[0](t) - torso[0](t)).max() > 1e-4      # less damping: another lag


def test_frontal_set_up_is_kept_by_structure_and_posture(monkeypatch):
    """The frontal excitation's kept steps (the element centres, frontal_rates' start rates,
    the comparison model's hip impact) give a case with other muscle levels the drive a cold
    computation gives, without computing them again, and hand out copies; another speed or
    geometry computes them anew."""
    import pickle

    from vom_mj.crash.scenario import excitations as ex
    from vom_mj.occupant.kept import Kept
    from vom_mj.sim import initial as initial_stage

    for name in ("CENTRES", "HIP_IMPACTS", "FRONTAL_POSTURES"):
        monkeypatch.setattr(ex, name, Kept(16, copy=getattr(ex, name).copy))
    calls = []
    real = initial_stage.frontal_rates
    monkeypatch.setattr(initial_stage, "frontal_rates",
                        lambda *a, **k: calls.append(a) or real(*a, **k))

    def drive(*sets):
        scn = S.load("frontal", ["comparison=false", *sets])
        table = scn.doc["excitation"]
        posture = initial_stage.posture_from_spec(scn.occupant, scn.doc.get("initial", {}))
        return ex.EXCITATIONS[table["kind"]](scn, table, posture)

    def same(a, b):
        return pickle.dumps((a.posture, a.notes)) == pickle.dumps((b.posture, b.notes))

    cold = drive('neck.nt.muscle_bending.level="9 ft*lbf"')
    assert len(calls) == 1
    base = drive()                              # other muscles: kept, not computed again
    assert len(calls) == 1 and same(base, cold)
    base.posture.euler_rates[:] = 99.0          # the caller's copy
    assert same(drive(), cold)
    drive('excitation.v0="20 mph"')             # another speed: computed anew
    assert len(calls) == 2
    longer = drive('parameters.element[1].length="12 in"')
    assert len(calls) == 3 and not same(longer, cold)


def test_batch_set_up_is_kept_by_its_inputs(monkeypatch):
    """prepare(simulation=False), a sweep case's start, keeps the drive, forcing and start
    posture by their inputs (the occupant without its Maxwell muscles, the excitation and
    [initial] tables, the step): a case with other muscle levels gets what a cold computation
    gives without the excitation being made again, each caller its own postures; another
    speed or geometry is made anew. The sweep's forcing tables and start state, kept by the
    same key, give a case after kept ones the rollout of the case set up cold (every memo
    emptied), bit for bit."""
    import pickle

    from vom_mj.crash.scenario import running
    from vom_mj.crash.sweep import compiled
    from vom_mj.crash.sweep import scenarios as sweep_scenarios
    from vom_mj.occupant.kept import Kept
    from vom_mj.sim.simulate import thread_rollout

    monkeypatch.setattr(running, "BATCH", Kept(16, copy=running._handed))
    monkeypatch.setattr(compiled, "TABLES", Kept(16))
    monkeypatch.setattr(sweep_scenarios, "STARTS", Kept(16))
    calls = []
    real = S.EXCITATIONS["lateral_pulse"]
    monkeypatch.setitem(S.EXCITATIONS, "lateral_pulse",
                        lambda *a: calls.append(1) or real(*a))

    def prep(*sets):
        return S.prepare(S.load("side", ["comparison=false", "duration=0.02", *sets]),
                         simulation=False)

    def numbers(p):
        t = np.linspace(0.0, 0.02, 7)
        return pickle.dumps((p.posture, p.drive.posture, p.drive.references,
                             p.forcing.table(t), p.forcing.names, p.forcing.where))

    cold = prep('neck.nt.muscle_bending.level="9 ft*lbf"')
    assert len(calls) == 1
    base = prep()                                # other muscles: kept, not made again
    assert len(calls) == 1 and numbers(base) == numbers(cold)
    base.posture.euler_rates[:] = 99.0           # the caller's copies
    base.drive.posture.euler[:] = 9.0
    assert numbers(prep()) == numbers(cold)
    assert numbers(prep('excitation.delta_v="17 mph"')) != numbers(cold)   # made anew
    assert len(calls) == 2
    prep('parameters.element[1].length="12 in"')   # another geometry: made anew
    assert len(calls) == 3

    adapter = sweep_scenarios.scenario_object("side")
    settings = {"duration": 0.02, "timestep": "auto"}

    def rollout(level):
        setup = adapter.setup({**settings, "neck.nt.muscle_bending.level": level},
                              build=compiled.setup_forced_once)
        m, d = setup.model, setup.data
        states, sensors = thread_rollout().rollout(m, d, setup.state[None], nstep=60)
        return setup.state.copy(), states, sensors

    for level in ("2 ft*lbf", "5 ft*lbf"):   # fill the memos
        rollout(level)
    warm = rollout("7 ft*lbf")
    for kept in (running.BATCH, compiled.TABLES, sweep_scenarios.STARTS):
        assert len(kept) >= 1
        kept.clear()
    cold_run = rollout("7 ft*lbf")
    for a, b in zip(warm, cold_run):
        np.testing.assert_array_equal(a, b)
