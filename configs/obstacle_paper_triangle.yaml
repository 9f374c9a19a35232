# The paper's Table 1 targets (section II) with one triangular no-fly zone, as in section III,
# Fig. 7b (the paper gives no coordinates for its triangle; this one lies across the routes
# of the zone-free optimum O-B-C-A-O). Two UAVs, min-max objective, 2 m margin.
name: obstacle-paper-triangle
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 10.0, start: [0, 0], altitude: 30}
  - {id: uav2, sysid: 2, speed: 10.0, start: [0, 0], altitude: 30}
targets:
  - {id: A, position: [35, 12], velocity: [-0.8, -4.5]}
  - {id: B, position: [-30, 20], velocity: [1, 2.4]}
  - {id: C, position: [-10, -42], velocity: [-1, -1]}
obstacles:
  - {id: radar1, polygon: [[-22, 8], [-8, 4], [-14, 22]]}
planner: {method: auto, time_limit: 30, obstacle_margin: 2.0}
mission: {capture_radius: 2.0, altitude_step: 5.0}
