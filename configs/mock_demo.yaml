# A demo fleet for the mocks: `python -m sitl_mocks --scenario configs/mock_demo.yaml --speedup 20`
name: mock-demo
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 10.0, start: [0, 0], altitude: 30, autopilot: ardupilot}
  - {id: uav2, sysid: 2, speed: 10.0, start: [5, 0], altitude: 30, autopilot: px4}
targets:
  - {id: A, position: [35, 12], velocity: [-0.8, -4.5]}
  - {id: B, position: [-30, 20], velocity: [1, 2.4]}
  - {id: C, position: [-10, -42], velocity: [-1, -1]}
sim:
  seed: 0
  speedup: 20
  vehicles:
    uav1: {max_speed: 15, telemetry_hz: 5}
    uav2: {max_speed: 15, faults: {loss: 0.05, duplicate: 0.02}}
  targets:
    A: {rate_hz: 2, noise_m: 1.0, reports: [adsb, global_position_int]}
    B:
      legs:                      # turns, stops and speed-ups from the scenario position
        - {t: 0, velocity: [1, 2.4]}
        - {t: 20, velocity: [0, 0]}
        - {t: 30, velocity: [-3, 0]}
    C:
      track:                     # timed points, linear in between, holds after the last
        - {t: 0, pos: [-10, -42]}
        - {t: 30, pos: [-40, -60]}
        - {t: 60, pos: [-40, -90]}
      silent_at: 45              # stops reporting
