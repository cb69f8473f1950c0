# Twenty-four casualties on a 60 x 40 m site, two robots from opposite corners, 20-minute budget (issue 29).
name: site_24_two
seed: 24
site:
  bounds: [0, 0, 60, 40]
  origin: {latitude: 38.9985, longitude: -77.0072}
obstacles:
  - {x: 28.8, y: 12.8, size: [1.5, 1.5], height: 1.2, yaw_deg: 0}
  - {x: 22.4, y: 31.6, size: [2, 2], height: 0.8, yaw_deg: 0}
  - {x: 9.9, y: 14.8, size: [4, 1], height: 2.0, yaw_deg: 45}
  - {x: 29.1, y: 28.8, size: [1, 4], height: 1.2, yaw_deg: 0}
  - {x: 51.4, y: 9.0, size: [3, 1], height: 0.8, yaw_deg: 0}
  - {x: 8.5, y: 33.0, size: [1.5, 1.5], height: 2.0, yaw_deg: 0}
  - {x: 39.1, y: 9.7, size: [3, 1], height: 1.2, yaw_deg: 0}
  - {x: 17.4, y: 8.3, size: [1.5, 1.5], height: 0.8, yaw_deg: 20}
  - {x: 36.4, y: 21.2, size: [3, 1], height: 2.5, yaw_deg: 20}
  - {x: 30.2, y: 20.9, size: [1.5, 1.5], height: 1.2, yaw_deg: 45}
  - {x: 48.5, y: 35.0, size: [3, 1], height: 1.2, yaw_deg: 20}
  - {x: 15.1, y: 30.4, size: [5, 1], height: 1.5, yaw_deg: 0}
  - {x: 48.4, y: 27.9, size: [1.5, 1.5], height: 1.2, yaw_deg: 0}
  - {x: 42.6, y: 21.9, size: [3, 1], height: 2.0, yaw_deg: 20}
casualties:
  - name: C01
    position: [6.1, 6.7]
    heading_deg: 315
    posture: prone
    tag_id: 373
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 8, breathing: regular}
  - name: C02
    position: [13.4, 7.5]
    heading_deg: 210
    posture: side
    tag_id: 114
    vitals: {heart_rate_bpm: 86, respiration_rate_bpm: 16, breathing: irregular}
  - name: C03
    position: [23.5, 5.9]
    heading_deg: 180
    posture: seated
    tag_id: 379
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 20, breathing: irregular}
    injuries:
      amputations: [{limb: right_leg, level: below}]
  - name: C04
    position: [33.0, 6.3]
    heading_deg: 120
    posture: standing
    tag_id: 162
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 12, breathing: regular}
  - name: C05
    position: [43.3, 6.0]
    heading_deg: 75
    posture: supine
    tag_id: 428
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 22, breathing: irregular}
  - name: C06
    position: [56.1, 6.3]
    heading_deg: 180
    posture: prone
    tag_id: 25
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 12, breathing: regular}
  - name: C07
    position: [4.7, 16.8]
    heading_deg: 240
    posture: side
    tag_id: 110
    vitals: {heart_rate_bpm: 126, respiration_rate_bpm: 18, breathing: regular}
  - name: C08
    position: [17.4, 13.1]
    heading_deg: 330
    posture: seated
    tag_id: 243
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 20, breathing: irregular}
  - name: C09
    position: [25.1, 17.3]
    heading_deg: 315
    posture: standing
    tag_id: 433
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 14, breathing: regular}
    injuries:
      amputations: [{limb: right_leg, level: below}]
  - name: C10
    position: [36.2, 14.7]
    heading_deg: 210
    posture: supine
    tag_id: 12
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 20, breathing: regular}
  - name: C11
    position: [44.0, 17.3]
    heading_deg: 180
    posture: prone
    tag_id: 56
    vitals: {heart_rate_bpm: 62, respiration_rate_bpm: 20, breathing: irregular}
  - name: C12
    position: [52.9, 16.3]
    heading_deg: 30
    posture: side
    tag_id: 271
    vitals: {heart_rate_bpm: 62, respiration_rate_bpm: 20, breathing: regular}
  - name: C13
    position: [6.7, 23.3]
    heading_deg: 285
    posture: seated
    tag_id: 340
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 22, breathing: irregular}
  - name: C14
    position: [14.1, 24.0]
    heading_deg: 165
    posture: standing
    tag_id: 333
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 16, breathing: regular}
  - name: C15
    position: [25.2, 24.3]
    heading_deg: 255
    posture: supine
    tag_id: 549
    vitals: {heart_rate_bpm: 62, respiration_rate_bpm: 16, breathing: regular}
    injuries:
      amputations: [{limb: left_leg, level: below}]
  - name: C16
    position: [37.0, 27.1]
    heading_deg: 345
    posture: prone
    tag_id: 150
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 8, breathing: regular}
  - name: C17
    position: [44.1, 27.0]
    heading_deg: 240
    posture: side
    tag_id: 94
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 22, breathing: irregular}
  - name: C18
    position: [52.8, 23.0]
    heading_deg: 195
    posture: seated
    tag_id: 183
    vitals: {heart_rate_bpm: 86, respiration_rate_bpm: 8, breathing: irregular}
  - name: C19
    position: [5.8, 36.5]
    heading_deg: 90
    posture: standing
    tag_id: 444
    vitals: {heart_rate_bpm: 110, respiration_rate_bpm: 8, breathing: regular}
  - name: C20
    position: [16.6, 37.5]
    heading_deg: 270
    posture: supine
    tag_id: 195
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 14, breathing: regular}
  - name: C21
    position: [26.8, 33.8]
    heading_deg: 75
    posture: prone
    tag_id: 200
    vitals: {heart_rate_bpm: 118, respiration_rate_bpm: 20, breathing: regular}
    injuries:
      amputations: [{limb: left_arm, level: below}]
  - name: C22
    position: [36.2, 37.1]
    heading_deg: 255
    posture: side
    tag_id: 209
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 8, breathing: regular}
  - name: C23
    position: [43.0, 35.0]
    heading_deg: 300
    posture: seated
    tag_id: 288
    vitals: {heart_rate_bpm: 102, respiration_rate_bpm: 20, breathing: regular}
  - name: C24
    position: [53.3, 33.2]
    heading_deg: 150
    posture: standing
    tag_id: 396
    vitals: {heart_rate_bpm: 86, respiration_rate_bpm: 8, breathing: irregular}
robots:
  - {name: alpha, start: {x: 2, y: 2, yaw_deg: 30}}
  - {name: bravo, start: {x: 58, y: 38, yaw_deg: 210}}
mission:
  radius_m: 2.5
  polygon_steps: 8
  time_budget_s: 1200
  exploration_spacing_m: 9
