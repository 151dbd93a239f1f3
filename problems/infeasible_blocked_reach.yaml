schema_version: 1
name: infeasible_blocked_reach
description: >-
  Must fail. An iiwa 14 pushes its hand into a square duct 0.26 m wide. The hand fits (its
  capsule has a 0.075 m radius), but the wrist follows it in, and soon the forearm is too
  thick to enter the duct at any elbow position: from some waypoint on, the four duct walls
  forbid every redundancy angle the joint limits leave, and resolve reports where and why.
arm:
  preset: iiwa14
scene:
  - {type: box, name: duct_top, size: [0.30, 0.30, 0.02],
     pose: {position: [0.77, 0.0, 0.50], rpy_deg: [0, 0, 0]}}
  - {type: box, name: duct_bottom, size: [0.30, 0.30, 0.02],
     pose: {position: [0.77, 0.0, 0.22], rpy_deg: [0, 0, 0]}}
  - {type: box, name: duct_left, size: [0.30, 0.02, 0.30],
     pose: {position: [0.77, 0.14, 0.36], rpy_deg: [0, 0, 0]}}
  - {type: box, name: duct_right, size: [0.30, 0.02, 0.30],
     pose: {position: [0.77, -0.14, 0.36], rpy_deg: [0, 0, 0]}}
task:
  line:
    start: {position: [0.55, 0.0, 0.36], rpy_deg: [0, 90, 0]}   # tool z along base +x
    end: {position: [0.88, 0.0, 0.36], rpy_deg: [0, 90, 0]}
    speed: 0.1
    samples: 60
solve:
  config: auto
expect:
  status: no feasible alpha
  report_contains: "'duct_top'"
