"""What a `vom run` writes, and `write_all` / `finish_summary`, which write it (docs/outputs.md
lists every column and key).

- `timeseries.csv`: one row per output interval, columns named with their units, Bowman's
  conventions (x forward, y right, z down; flexion negative pitch, lean right positive roll,
  turn right positive yaw); VOM columns, then the comparison model's (`cmp_` prefix).
- `timeseries.npz`: every quantity at every integration step, full float64 precision, plus
  the raw MuJoCo trajectories. NumPy's .npz because it keeps n-d arrays with their shapes
  losslessly, is compressed, loads with numpy alone (`np.load`) and needs no new dependency;
  the CSV is the readable sample, the .npz the full record.
- `summary.json`: peaks with their times, stop contacts (start, end, direction), peak moment
  per law per joint, neck extension and compression extremes, head angular velocity and
  acceleration peaks, for VOM and the comparison model; all from the full record, so nothing
  between output samples is missed.
- PNG plots of the thesis's figure set, VOM beside the comparison model.
- `channels.csv`: the standard crash-test channels (head, upper neck, T1) in SAE J211 axes and
  signs, CFC filtered, at every step (channels.py); `criteria.csv` and summary.json's
  `criteria`: HIC15/36, head 3 ms, BrIC, Nij, NIC and peaks (criteria.py), each with its unit,
  channels and CFC; `isomme/`: the channels as an ISO-MME test (isomme.py).

Angles in reports are continuous in time: when a pitch passes +-90 deg the report continues on
the equivalent Euler branch (yaw + 180, 180 - pitch, roll + 180) instead of jumping, and yaw and
roll are unwrapped; Bowman's integrated coordinates are continuous in the same way.

The record these are made from is record.py (`Record`), the columns, CSV, NPZ and summary
tables.py, the figures plots.py; this module writes them into an output folder in order.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import isomme
from .channels import criteria_table, raw_kinematics, standard_channels
from .plots import (
    plot_head,
    plot_head_kinematics,
    plot_joint_paths,
    plot_moments,
    plot_neck,
    plot_sticks,
)
from .record import Record
from .tables import (
    _plain,
    comparison_columns,
    summary,
    vom_columns,
    write_channels_csv,
    write_criteria_csv,
    write_csv,
    write_npz,
)

# ---------------------------------------------------------------------------------------------
# Everything

def write_all(rec: Record, out: Path) -> list[str]:
    """Write CSV, NPZ and PNG plots into `out`; returns the file names (summary.json comes
    from finish_summary once the video is done)."""
    out = Path(out)
    rec.cols = vom_columns(rec)
    rec.ccols = comparison_columns(rec)
    allcols = {**rec.cols, **rec.ccols}
    write_csv(out / "timeseries.csv", allcols, rec.scenario.output_interval)
    write_npz(out / "timeseries.npz", rec, allcols)
    files = ["timeseries.csv", "timeseries.npz"]
    for plot in (plot_head, plot_joint_paths, plot_moments, plot_neck, plot_head_kinematics,
                 plot_sticks):
        files += plot(rec, out)
    files += write_standard(rec, out)
    if getattr(rec.sim, "vehicle", None) is not None:   # an occupant in a vehicle
        from .restraints import write_vehicle

        more, rec.vehicle = write_vehicle(rec.sim, rec.traj, out)
        files += more
    return files


def write_standard(rec: Record, out: Path) -> list[str]:
    """channels.csv, criteria.csv and the ISO-MME test `isomme/`; keeps the channels and
    criteria on the record (`rec.standard`) for the summary."""
    if len(rec.traj.time) < 4:     # the CFC filter needs four samples
        rec.standard = {"channels": {}, "criteria": {}}
        return []
    raw = raw_kinematics(rec.sim, rec.traj)
    chans = standard_channels(raw)
    crit = criteria_table(raw, chans)
    rec.standard = {"channels": chans, "criteria": crit}
    write_channels_csv(out / "channels.csv", raw["time"], chans)
    write_criteria_csv(out / "criteria.csv", crit)
    scn = rec.scenario
    number = "VOM-" + "".join(c if c.isalnum() else "-" for c in scn.name.upper())
    iso = isomme.write(out / "isomme", number, raw["time"], chans, title=scn.title,
                       comments=[("SAE J211 axes: x forward, y right, z down; kinematic "
                                  "accelerations (gravity not included)")])
    assert iso, "the ISO-MME writer wrote nothing"
    return ["channels.csv", "criteria.csv", "isomme"]     # isomme: a folder (isomme.py)


def finish_summary(rec: Record, out: Path, files: list[str], video_note: str,
                   wall_s: float) -> dict:
    doc = summary(rec, rec.cols, rec.ccols)
    standard = getattr(rec, "standard", None)
    if standard is not None:
        doc["criteria"] = standard["criteria"]
    if getattr(rec, "vehicle", None) is not None:
        doc["vehicle"] = rec.vehicle
    doc["outputs"] = {"files": files + ["summary.json"], "video": video_note,
                      "wall_time_s": wall_s}
    (Path(out) / "summary.json").write_text(json.dumps(_plain(doc), indent=1))
    return doc
