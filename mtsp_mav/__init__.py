"""mtsp-mav: plan, upload and supervise UAV intercepts of moving targets over MAVLink."""
import os as _os

# pymavlink picks its wire protocol when mavutil is first imported: force MAVLink 2 before any
# module of this package (or a user of it) gets there first with MAVLink 1.
_os.environ["MAVLINK20"] = "1"
