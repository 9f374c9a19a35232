"""MAVLink link layer, shaped like MAVSDK: one module per micro-service.

- connection.py: pymavlink connections from URLs, MAVLink 2, event-driven reading
- station.py: the ground station: links, own heartbeat, vehicle discovery and state, target reports
- mission_client.py: mission upload / download / clear / set current
- commands.py: COMMAND_LONG with COMMAND_ACK, retries, arm, modes, start, RTL, land
- signing.py: MAVLink 2 signing keys from a file or the environment
"""
