# Three random star-shaped no-fly zones (2 m margin), 8 moving targets, 2 UAVs (benchmark case).
name: obstacle-three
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
targets:
- id: A
  position: [44.4, -56.3]
  velocity: [-1.41, -2.15]
- id: B
  position: [36.6, 64.0]
  velocity: [0.09, -1.57]
- id: C
  position: [75.7, -79.5]
  velocity: [-2.06, 1.62]
- id: D
  position: [-4.1, -70.7]
  velocity: [-0.59, 2.17]
- id: E
  position: [74.2, -44.9]
  velocity: [-1.54, 1.12]
- id: F
  position: [22.6, -60.7]
  velocity: [-0.02, -0.95]
- id: G
  position: [50.4, 13.4]
  velocity: [0.77, 2.7]
- id: H
  position: [70.2, -66.2]
  velocity: [-2.08, -2.04]
obstacles:
- id: zone1
  polygon:
  - [-56.5, -35.6]
  - [-73.5, -38.9]
  - [-79.2, -49.4]
- id: zone2
  polygon:
  - [-64.9, -3.4]
  - [-70.4, -13.4]
  - [-67.8, -18.0]
  - [-76.9, -26.6]
  - [-67.5, -25.1]
  - [-62.5, -27.1]
  - [-45.7, -21.8]
- id: zone3
  polygon:
  - [50.9, -70.6]
  - [34.2, -65.5]
  - [38.6, -83.3]
  - [57.3, -81.3]
planner: {method: auto, time_limit: 30, obstacle_margin: 2.0}
mission: {capture_radius: 2.0}
