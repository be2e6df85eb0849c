"""MAVLink on the wire: the dialect, the MAVLink 2 codec (encoder, robust parser, signing),
links (connection strings -> non-blocking sockets) and the telemetry log. Imports nothing else
of mavbridge."""
