"""Wire formats of the robots' links, for the harness (hil/), the ground
station (ground_station/) and the tests; imports nothing of either.

``mavlink_dialect``: the covctl MAVLink 2 dialect (pymavlink, generated from
protocol/covctl.xml); ``can_db``: the CAN databases (cantools, protocol/*.dbc);
``can_stream``: CAN frames over a byte stream, as the host node HAL reads
them, with a python-can bus; ``ned``: the East-North <-> NED conversion (the
only place on the Python side); ``signing``: MAVLink 2 signing keys;
``mav_fast``: the harness's fast MAVLink 2 receive and pack paths (pymavlink's
messages and bytes); ``mav_parse``: draining a pymavlink parser.
"""
