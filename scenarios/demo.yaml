# One casualty on an open site: the scenario a new user runs first.
name: demo
seed: 1
site:
  bounds: [0, 0, 20, 20]
  origin: {latitude: 39.0002, longitude: -77.0004}
casualties:
  - name: casualty-A
    position: [10, 9]
    heading_deg: 30
    posture: supine
    tag_id: 12
    vitals: {heart_rate_bpm: 92, respiration_rate_bpm: 18}
    injuries:
      amputations: [{limb: left_leg, level: below}]
robot:
  start: {x: 2, y: 2, yaw_deg: 45}
mission:
  radius_m: 2.5
  polygon_steps: 8
  time_budget_s: 600
expected:
  reported: 1
