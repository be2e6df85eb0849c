"""Failsafes: who was heard from when, and what to do when they fall silent.

    OFFBOARD and no setpoint for COM_OF_LOSS_T (0.5 s)                -> POSITION hold
    flying and no ground-station HEARTBEAT for COM_DL_LOSS_T (5 s)   -> LAND (then disarm)
    flying in STABILIZED and no sticks for COM_RC_LOSS_T (0.5 s)       -> POSITION hold

The ground-station watch starts with the first HEARTBEAT from a MAV_TYPE_GCS, so a vehicle
nobody has talked to yet flies on. Times are link time: wall-clock seconds when the bridge runs
paced (a link is silent in real seconds whatever --speed is), simulation time otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import modes


@dataclass
class LinkWatch:
    gcs: float | None = None  # last ground-station HEARTBEAT
    setpoint: float | None = None  # last accepted offboard setpoint
    sticks: float | None = None  # last accepted MANUAL_CONTROL / RC_CHANNELS_OVERRIDE

    @staticmethod
    def fresh(last: float | None, now: float, timeout: float) -> bool:
        return last is not None and now - last <= timeout


def check(mode: modes.FlightMode, flying: bool, watch: LinkWatch, now: float, offboard_timeout: float,
          gcs_timeout: float, sticks_timeout: float) -> tuple[modes.FlightMode, str] | None:
    """The failsafe mode to switch to and why, or None."""
    if flying and mode is not modes.LAND and watch.gcs is not None and now - watch.gcs > gcs_timeout:
        return modes.LAND, f"GCS lost {gcs_timeout:g} s -> LAND"
    if mode is modes.OFFBOARD and not watch.fresh(watch.setpoint, now, offboard_timeout):
        return modes.POSITION, f"offboard lost {offboard_timeout:g} s -> POSITION"
    if flying and mode is modes.STABILIZED and not watch.fresh(watch.sticks, now, sticks_timeout):
        return modes.POSITION, f"sticks lost {sticks_timeout:g} s -> POSITION"
    return None
