"""Campaigns: many PX4 or ArduPilot missions on quad.fmu, spread over Dask, judged on the true state.

spec      the campaign file (TOML) and its expansion into runs
plan      QGroundControl .plan missions (and the same items inline)
instances machine-wide instance numbers: a lock per number, every port of it checked free
gcs       the ground-station client of one run: mission upload, arming, modes, telemetry
flight    one run: the autopilot process, the plant in a thread, the client; a subprocess of its own
metrics   what a run is judged on, from the FMU's true state and the autopilot's estimate
runner    the Dask fan-out: one flight per worker slot, timeouts, progress
store     results on disk: one file per finished run (resume), the table, the trajectories
report    the self-contained HTML report
cli       `mavbridge campaign FILE.toml`

The user's page is docs/campaigns.md.
"""
