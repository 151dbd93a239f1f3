schema_version: 1
name: table_wiping_under_shelf
description: >-
  An iiwa 14 with a 0.15 m wiping tool wipes a zigzag 5 cm above a table while a shelf hangs
  over the table's far half. The elbow's natural high position is inside the shelf, so the
  elbow has to stay low and to the side for the whole path.
arm:
  preset: iiwa14
  tool: {position: [0, 0, 0.15], rpy_deg: [0, 0, 0]}
  collision:
    tool_capsules:
      - {name: wiper, p0: [0, 0, 0], p1: [0, 0, 0.10], radius: 0.025}
scene:
  - type: box
    name: table
    size: [0.8, 1.4, 0.05]
    pose: {position: [0.6, 0, 0.075], rpy_deg: [0, 0, 0]}   # top at z = 0.10 m
  - type: box
    name: shelf
    size: [0.5, 1.4, 0.03]
    pose: {position: [0.65, 0, 0.62], rpy_deg: [0, 0, 0]}   # underside at z = 0.605 m
task:
  via:
    points:
      - {position: [0.45, -0.30, 0.15], rpy_deg: [180, 0, 0]}
      - {position: [0.45, 0.30, 0.15], rpy_deg: [180, 0, 0]}
      - {position: [0.55, 0.30, 0.15], rpy_deg: [180, 0, 0]}
      - {position: [0.55, -0.30, 0.15], rpy_deg: [180, 0, 0]}
      - {position: [0.65, -0.30, 0.15], rpy_deg: [180, 0, 0]}
      - {position: [0.65, 0.30, 0.15], rpy_deg: [180, 0, 0]}
    speed: 0.1
    dt: 0.08
solve:
  config: 6
