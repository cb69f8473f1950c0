# Twelve casualties in mixed postures on a cluttered 40 x 34 m site, 20-minute budget.
name: site_12
seed: 12
site:
  bounds: [0, 0, 40, 34]
  origin: {latitude: 38.9985, longitude: -77.0072}
obstacles:
  - {x: 10, y: 10, size: [3, 1], height: 1.5, yaw_deg: 0}
  - {x: 20, y: 10, size: [1, 4], height: 2.0, yaw_deg: 0}
  - {x: 29, y: 11, size: [4, 1], height: 1.2, yaw_deg: 20}
  - {x: 11, y: 21, size: [1, 5], height: 2.0, yaw_deg: 0}
  - {x: 21, y: 21, size: [5, 1], height: 1.0, yaw_deg: 0}
  - {x: 30, y: 21, size: [2, 2], height: 2.5, yaw_deg: 45}
  - {x: 19, y: 30, size: [3, 1], height: 1.5, yaw_deg: 0}
  - {x: 3, y: 12, size: [2, 1], height: 0.4, yaw_deg: 0}
  - {x: 37, y: 30, size: [1.5, 1.5], height: 1.0, yaw_deg: 0}
  - {x: 28, y: 2, size: [2, 1], height: 0.8, yaw_deg: 0}
casualties:
  - name: C01
    position: [6, 6]
    heading_deg: 315
    posture: supine
    tag_id: 3
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 18, breathing: regular}
  - name: C02
    position: [14, 5]
    heading_deg: 60
    posture: prone
    tag_id: 10
    vitals: {heart_rate_bpm: 126, respiration_rate_bpm: 20, breathing: regular}
  - name: C03
    position: [23, 7]
    heading_deg: 165
    posture: side
    tag_id: 17
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 8, breathing: regular}
    injuries:
      amputations: [{limb: left_arm, level: below}]
  - name: C04
    position: [32, 6]
    heading_deg: 300
    posture: seated
    tag_id: 24
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 18, breathing: regular}
  - name: C05
    position: [7, 16]
    heading_deg: 255
    posture: standing
    tag_id: 31
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 16, breathing: irregular}
  - name: C06
    position: [17, 15]
    heading_deg: 210
    posture: supine
    tag_id: 38
    vitals: {heart_rate_bpm: 62, respiration_rate_bpm: 14, breathing: regular}
    injuries:
      amputations: [{limb: right_leg, level: above}]
  - name: C07
    position: [26, 17]
    heading_deg: 150
    posture: prone
    tag_id: 45
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 14, breathing: regular}
  - name: C08
    position: [34, 15]
    heading_deg: 270
    posture: side
    tag_id: 52
    vitals: {heart_rate_bpm: 86, respiration_rate_bpm: 8, breathing: regular}
    tag_occluded: true
  - name: C09
    position: [6, 27]
    heading_deg: 240
    posture: seated
    tag_id: 59
    vitals: {heart_rate_bpm: 86, respiration_rate_bpm: 12, breathing: regular}
  - name: C10
    position: [15, 26]
    heading_deg: 30
    posture: supine
    tag_id: 66
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 22, breathing: regular}
    injuries:
      amputations: [{limb: left_leg, level: below}, {limb: right_leg, level: below}]
  - name: C11
    position: [25, 28]
    heading_deg: 315
    posture: prone
    tag_id: 73
    vitals: {heart_rate_bpm: 62, respiration_rate_bpm: 8, breathing: irregular}
  - name: C12
    position: [33, 26]
    heading_deg: 30
    posture: side
    tag_id: 80
    vitals: {heart_rate_bpm: 126, respiration_rate_bpm: 16, breathing: regular}
robot:
  start: {x: 2, y: 2, yaw_deg: 30}
mission:
  radius_m: 2.5
  polygon_steps: 8
  time_budget_s: 1200
  exploration_spacing_m: 9
expected:
  reported: 12
