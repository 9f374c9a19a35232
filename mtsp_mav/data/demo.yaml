# The embedded default of `mtsp-mav demo` (and `make demo`): three mock UAVs, seven moving
# targets, one of which turns unexpectedly and one of which speeds up mid-mission.
name: demo
objective: makespan
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicles:
  - {id: uav1, sysid: 1, speed: 12.0, start: [0, 0], altitude: 30, autopilot: ardupilot}
  - {id: uav2, sysid: 2, speed: 12.0, start: [10, 0], altitude: 30, autopilot: px4}
  - {id: uav3, sysid: 3, speed: 10.0, start: [-10, 0], altitude: 30, autopilot: ardupilot}
targets:
  - {id: T1, sysid: 101, position: [180, 120], velocity: [-1.5, 2.0]}
  - {id: T2, sysid: 102, position: [-150, 200], velocity: [2.0, 0.5]}
  - {id: T3, sysid: 103, position: [220, -160], velocity: [-2.5, -1.0]}
  - {id: T4, sysid: 104, position: [-240, -100], velocity: [1.0, -2.0]}
  - {id: T5, sysid: 105, position: [60, 260], velocity: [-2.0, -1.0]}
  - {id: T6, sysid: 106, position: [-60, -250], velocity: [2.5, 1.0]}
  - {id: T7, sysid: 107, position: [300, 40], velocity: [-1.0, -3.0]}
mission: {capture_radius: 3.0, acceptance_radius: 1.0, altitude_step: 5.0, finish: rtl}
supervisor: {replan_budget: 1.0, drift_threshold: 8.0, target_timeout: 15.0, climb_rate: 3.0}
sim:
  seed: 7
  vehicles:
    uav1: {max_speed: 15, climb_rate: 3.0}
    uav2: {max_speed: 15, climb_rate: 3.0}
    uav3: {max_speed: 15, climb_rate: 3.0}
  targets:
    T1: {rate_hz: 2, noise_m: 1.0}
    T2:
      rate_hz: 2
      noise_m: 1.0
      legs:                      # turns north unexpectedly at t = 15 s
        - {t: 0, velocity: [2.0, 0.5]}
        - {t: 15, velocity: [0.0, 3.0]}
    T3: {rate_hz: 2, noise_m: 1.0}
    T4: {rate_hz: 2, noise_m: 1.0, reports: [adsb, global_position_int]}
    T5:
      rate_hz: 2
      noise_m: 1.0
      legs:                      # speeds up at t = 10 s
        - {t: 0, velocity: [-2.0, -1.0]}
        - {t: 10, velocity: [-4.0, -2.0]}
    T6: {rate_hz: 2, noise_m: 1.0}
    T7: {rate_hz: 2, noise_m: 1.0}
