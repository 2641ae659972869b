"""Stage 8, validation: the model against measured people (not mathematics: that is verify/).

Holds the measured data the project ships with its provenance (data/: the NBDL frontal
volunteer means and bands), the ISO/TS 18571 objective rating of a model channel against a
measured one (rating.py), the NBDL validation runs and their report (`vom validate nbdl`,
docs/validation-nbdl.md), and the calibration of occupant parameters to measured cases
(`vom calibrate`).

Modules (each imports only those above it): staging.py (running cases into a staged output folder; JSON-safe summaries), rating.py (ISO/TS 18571: corridor, phase, DTW
magnitude, slope and overall scores with the standard's parameters; held sub-score by sub-score
to objective-rating-metrics 1.3, tests/test_rating.py), nbdl.py (the NBDL data and derived
channels, the table of compared channels with the one axis conversion from Bowman's to the
laboratory's, the model's channels from a run, peaks, the targets), command.py (`vom validate
nbdl`: runs both cases, writes ratings.csv/md, channels, plots and summary.json through
vom_mj.report.outputs.staged_dir). scripts/validation_report.py writes docs/validation-nbdl.md.
The restrained occupant against the same volunteers, driven by the sled pulse alone (issue 12):
nbdl_sled.py (the T1 channels in the sled frame beside the head channels, their ratings and
targets), sled_command.py (`vom validate nbdl-sled`), sled_fit.py (restraint values fitted on
8 g by scipy's differential evolution, written to a vehicle file);
scripts/validation_vehicle.py writes docs/validation-nbdl-sled.md.

Takes: scenarios and their runs (crash), standard channels, CFC filters and injury criteria
(report), the occupant files (occupant).
Hands up: the `vom validate` and `vom calibrate` commands, rating tables, fitted occupant files.
"""
