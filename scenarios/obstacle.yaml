# A wall stands between the robot and the casualty: the approach must plan around it.
name: obstacle
seed: 3
site:
  bounds: [0, 0, 24, 16]
  origin: {latitude: 39.0010, longitude: -77.0010}
obstacles:
  - {x: 10, y: 6, size: [1.0, 9.0], height: 2.0}
casualties:
  - name: behind-the-wall
    position: [15, 5]
    heading_deg: 90
    posture: prone
    tag_id: 31
    vitals: {heart_rate_bpm: 104, respiration_rate_bpm: 24}
robot:
  start: {x: 4, y: 5, yaw_deg: 0}
people_sensor: {range_m: 14}
mission:
  time_budget_s: 600
  exploration_spacing_m: 6
expected:
  reported: 1
