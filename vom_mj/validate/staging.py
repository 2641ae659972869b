"""What the validation commands share (`vom validate nbdl`, `vom validate nbdl-sled`): running
their cases into a staged output folder, all or nothing (vom_mj.report.outputs: the folder is
checked before anything runs, written in a temporary folder beside it and renamed at the end),
and the JSON-safe copy of a summary."""

from __future__ import annotations

import math

import numpy as np

ESTIMATE_BYTES = 8 * 2**20   # what a validation's outputs take on disk, at most (bytes)


def plain(obj):
    """A JSON-safe copy (numpy numbers to floats, non-finite to None)."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def run_staged(out, kind: str, run, write, plots: bool = True) -> dict:
    """Check `out`, run the cases (`run()` -> runs) and write them (`write(folder, runs,
    plots=...)` -> summary) into the staged folder; the summary with its `out`. A write that
    finds a run unusable (ValueError: too short for the interval, a signal not finite) is a
    ScenarioError (bad input, exit 2), and nothing is left behind."""
    from ..report import outputs

    target = outputs.check_target(out, "dir", ESTIMATE_BYTES)
    with outputs.staged_dir(target, ESTIMATE_BYTES, kind=kind, checked=target) as tmp:
        runs = run()
        try:
            summary = write(tmp, runs, plots=plots)
        except ValueError as exc:
            from ..crash.scenario import ScenarioError

            raise ScenarioError(str(exc)) from None
    summary["out"] = str(target)
    return summary
