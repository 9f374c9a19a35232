# Qu, Xi, Girard: Table 1 with two UAVs and the min-max objective (paper Fig. 5).
# The paper's optimum is O-C-A-O and O-B-O.
name: paper-two-uav
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 10.0, start: [0, 0], altitude: 30}
  - {id: uav2, sysid: 2, speed: 10.0, start: [0, 0], altitude: 30}
targets:
  - {id: A, position: [35, 12], velocity: [-0.8, -4.5]}
  - {id: B, position: [-30, 20], velocity: [1, 2.4]}
  - {id: C, position: [-10, -42], velocity: [-1, -1]}
obstacles: []
planner: {method: auto, time_limit: 30}
mission: {capture_radius: 2.0, altitude_step: 5.0}
