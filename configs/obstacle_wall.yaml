# A wall between the depot and a target that moves north behind it: the vehicle detours
# through the wall's lower end corners (10, -5) and (11, -5). Catch time by hand geometry:
# tau = 2.382056 s (see tests/test_zones.py::test_wall_forces_detour_through_end_corners).
name: obstacle-wall
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 10.0, start: [0, 0], altitude: 30}
targets:
  - {id: T, position: [20, 0], velocity: [0, 1]}
obstacles:
  - {id: wall, polygon: [[10, -5], [11, -5], [11, 20], [10, 20]]}
planner: {method: auto, time_limit: 30}
mission: {capture_radius: 2.0}
