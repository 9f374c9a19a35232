# Eight random star-shaped no-fly zones (2 m margin), 10 moving targets, 3 UAVs (benchmark case).
name: obstacle-eight
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
- id: uav1
  sysid: 1
  speed: 10.0
  start: [0, 0]
  altitude: 30
- id: uav2
  sysid: 2
  speed: 10.0
  start: [0, 0]
  altitude: 30
- id: uav3
  sysid: 3
  speed: 10.0
  start: [0, 0]
  altitude: 30
targets:
- id: A
  position: [-41.1, -80.2]
  velocity: [-2.52, 0.54]
- id: B
  position: [85.4, -62.4]
  velocity: [-0.53, -0.05]
- id: C
  position: [42.6, 97.9]
  velocity: [1.75, 1.14]
- id: D
  position: [11.7, -22.8]
  velocity: [0.4, -0.87]
- id: E
  position: [42.9, 61.7]
  velocity: [-0.65, -1.92]
- id: F
  position: [37.3, -49.2]
  velocity: [1.32, -1.36]
- id: G
  position: [-26.0, -66.7]
  velocity: [0.49, 0.26]
- id: H
  position: [-12.9, -96.1]
  velocity: [-0.36, -2.17]
- id: I
  position: [87.0, 48.6]
  velocity: [0.26, -1.55]
- id: J
  position: [51.7, -86.9]
  velocity: [0.2, 0.53]
obstacles:
- id: zone1
  polygon:
  - [-36.4, 85.1]
  - [-25.2, 67.8]
  - [-22.7, 72.7]
- id: zone2
  polygon:
  - [1.1, -31.2]
  - [-0.2, -32.9]
  - [-4.0, -28.3]
  - [1.8, -53.6]
- id: zone3
  polygon:
  - [34.2, 66.9]
  - [29.1, 78.0]
  - [21.0, 77.0]
  - [14.3, 75.4]
  - [16.6, 71.1]
- id: zone4
  polygon:
  - [-46.5, -19.0]
  - [-69.5, -15.1]
  - [-65.0, -25.7]
- id: zone5
  polygon:
  - [81.3, 43.0]
  - [69.5, 43.9]
  - [64.9, 43.3]
  - [60.9, 35.0]
  - [72.8, 22.4]
- id: zone6
  polygon:
  - [42.3, -37.2]
  - [41.8, -35.5]
  - [40.5, -32.4]
  - [32.4, -34.5]
  - [18.5, -37.7]
  - [25.2, -47.7]
  - [26.3, -48.2]
- id: zone7
  polygon:
  - [69.5, 25.7]
  - [71.1, 31.6]
  - [68.6, 29.8]
  - [64.6, 25.7]
  - [57.4, 24.3]
  - [47.5, 13.1]
- id: zone8
  polygon:
  - [82.1, 27.8]
  - [79.9, 31.3]
  - [75.2, 35.7]
  - [63.5, 23.7]
  - [65.2, 21.8]
  - [86.6, 9.6]
planner: {method: auto, time_limit: 30, obstacle_margin: 2.0}
mission: {capture_radius: 2.0}
