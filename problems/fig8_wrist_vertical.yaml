schema_version: 1
name: fig8_wrist_vertical
description: >-
  The seed paper's Fig. 8 on an iiwa 14: the hand turns from pointing forward to pointing
  straight up while the elbow stays as high as the constraints allow (preference elbow_up).
  Joint 6 is limited to ±90° (the seed's eq. 20), so part way the highest elbow would bend the
  wrist too far: q6 rides its limit and the elbow ends about 0.34 m lower than it started.
arm:
  preset: iiwa14
  lower_deg: {6: -90}
  upper_deg: {6: 90}
task:
  line:
    start: {position: [0.55, 0.15, 0.55], rpy_deg: [0, 90, 0]}   # tool z along base +x
    end: {position: [0.55, 0.15, 0.55], rpy_deg: [0, 0, 0]}      # tool z straight up
    duration: 8.0
    samples: 200
solve:
  config: {shoulder: 1, elbow: -1, wrist: -1}
  options:
    preference: elbow_up
