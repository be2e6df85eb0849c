"""The MAVLink dialect the bridge speaks: MAVLink 2, `development` (common plus the standard-modes
messages AVAILABLE_MODES and CURRENT_MODE).

Imported directly (not through mavutil), so no environment variable decides the protocol version.
"""

from pymavlink.dialects.v20 import development as mavlink

__all__ = ["mavlink"]
