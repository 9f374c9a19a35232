# Qu, Xi, Girard: Table 1, one UAV (paper Fig. 4a). The paper's optimum is O-B-C-A-O.
name: paper-single-uav
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 10.0, start: [0, 0], home: [0, 0], start_time: 0.0, altitude: 30}
targets:
  - {id: A, position: [35, 12], velocity: [-0.8, -4.5]}
  - {id: B, position: [-30, 20], velocity: [1, 2.4]}
  - {id: C, position: [-10, -42], velocity: [-1, -1]}
obstacles: []
planner: {method: auto, time_limit: 30}
