"""MAVLink link layer, shaped like MAVSDK: one module per micro-service.

- connection.py: pymavlink connections from URLs, MAVLink 2, event-driven reading
- station.py: the ground station: links, own heartbeat, vehicle discovery and state, target reports
- mission_client.py: mission upload / download / clear / set current
- commands.py: COMMAND_LONG / COMMAND_INT with COMMAND_ACK, retries, arm, modes, start, RTL, land, reposition
- signing.py: MAVLink 2 signing keys from a file or the environment
- fence.py, stored_form.py, params.py, start.py, guided.py, telemetry.py, vehicle_clock.py, statustext.py,
  waiting.py: geofences, stored forms, parameters, starting, guided setpoints, streams, vehicle time,
  STATUSTEXT reassembly, bounded waits

The upload / download commands that use it are the application's (`app/cli_link.py`).
"""
