"""The mission protocol with room for no items: every list (mission, fence, rally) is empty.

Downloads get MISSION_COUNT 0; an upload of 0 items or a clear is acknowledged ACCEPTED; an
upload of items is refused with NO_SPACE; item requests get INVALID_SEQUENCE.
"""

from __future__ import annotations

from collections.abc import Callable

from ..wire.dialect import mavlink as M


class MissionService:
    def __init__(self, send: Callable) -> None:
        self.send = send

    def _ack(self, msg, result: int) -> None:
        self.send(M.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                                getattr(msg, "mission_type", 0)))

    def handle(self, msg) -> None:
        t = msg.get_type()
        if t == "MISSION_REQUEST_LIST":
            self.send(M.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                      msg.mission_type))
        elif t == "MISSION_COUNT":
            self._ack(msg, M.MAV_MISSION_ACCEPTED if msg.count == 0 else M.MAV_MISSION_NO_SPACE)
        elif t == "MISSION_CLEAR_ALL":
            self._ack(msg, M.MAV_MISSION_ACCEPTED)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._ack(msg, M.MAV_MISSION_INVALID_SEQUENCE)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._ack(msg, M.MAV_MISSION_ERROR)  # no upload in progress
