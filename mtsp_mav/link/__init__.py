"""MAVLink link layer, shaped like MAVSDK: one module per micro-service.

- connection.py: pymavlink connections from URLs, MAVLink 2, event-driven reading
- station.py: the ground station: links, own heartbeat, vehicle discovery and state, target reports
- mission_client.py: mission upload / download / clear / set current
- commands.py: COMMAND_LONG / COMMAND_INT with COMMAND_ACK, retries, arm, modes, start, RTL, land, reposition
- signing.py: MAVLink 2 signing keys from a file or the environment
- cli_commands.py: `mtsp-mav upload` / `mtsp-mav download` of .plan / .waypoints files
"""
