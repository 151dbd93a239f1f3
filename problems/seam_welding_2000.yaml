schema_version: 1
name: seam_welding_2000
description: >-
  An iiwa 14 with a 0.20 m welding torch welds a round cover onto a plate: a circular seam of
  radius 0.15 m, 300° of arc in 30 s, sampled at 2,000 waypoints. The torch leans 20° and
  turns with the seam, so joints 1 and 7 sweep while the elbow stays smooth over many closely
  spaced waypoints; the torch tip runs 2 cm above the plate.
arm:
  preset: iiwa14
  tool: {position: [0, 0, 0.20], rpy_deg: [0, 0, 0]}
  collision:
    tool_capsules:
      - {name: torch, p0: [0, 0, 0], p1: [0, 0, 0.14], radius: 0.025}
scene:
  - {type: box, name: plate, size: [0.42, 0.42, 0.04],
     pose: {position: [0.55, 0.0, 0.26], rpy_deg: [0, 0, 0]}}   # top at z = 0.28 m
task:
  arc:
    center: [0.55, 0.0, 0.30]
    axis: [0, 0, 1]
    start: {position: [0.40, 0.0, 0.30], rpy_deg: [180, 20, 0]}   # torch down, leaning 20°
    angle_deg: 300
    duration: 30.0
    samples: 2000
solve:
  config: 0
