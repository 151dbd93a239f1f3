schema_version: 1
name: bin_picking_past_pole
description: >-
  An iiwa 14 with a 0.15 m gripper reaches down into a bin (four walls and a floor, all boxes),
  drags a part towards the bin's right wall, lifts it out and swings it to a drop-off on the
  left. A column (a capsule) stands at the bin's near right corner, so the elbow cannot hang
  out to the right while the gripper is in the bin.
arm:
  preset: iiwa14
  tool: {position: [0, 0, 0.15], rpy_deg: [0, 0, 0]}
  collision:
    tool_capsules:
      - {name: gripper, p0: [0, 0, 0], p1: [0, 0, 0.12], radius: 0.04}
scene:
  - {type: box, name: bin_floor, size: [0.38, 0.38, 0.02],
     pose: {position: [0.55, 0.0, 0.01], rpy_deg: [0, 0, 0]}}
  - {type: box, name: bin_near_wall, size: [0.02, 0.38, 0.25],
     pose: {position: [0.37, 0.0, 0.125], rpy_deg: [0, 0, 0]}}
  - {type: box, name: bin_far_wall, size: [0.02, 0.38, 0.25],
     pose: {position: [0.73, 0.0, 0.125], rpy_deg: [0, 0, 0]}}
  - {type: box, name: bin_left_wall, size: [0.38, 0.02, 0.25],
     pose: {position: [0.55, 0.18, 0.125], rpy_deg: [0, 0, 0]}}
  - {type: box, name: bin_right_wall, size: [0.38, 0.02, 0.25],
     pose: {position: [0.55, -0.18, 0.125], rpy_deg: [0, 0, 0]}}
  - {type: capsule, name: column, radius: 0.04, length: 1.2,
     pose: {position: [0.32, -0.22, 0.6], rpy_deg: [0, 0, 0]}}   # vertical, z from 0 to 1.2 m
task:
  via:
    points:
      - {position: [0.55, 0.0, 0.55], rpy_deg: [180, 0, 0]}     # above the bin, gripper down
      - {position: [0.55, 0.0, 0.15], rpy_deg: [180, 0, 0]}     # 0.13 m above the floor
      - {position: [0.55, -0.08, 0.15], rpy_deg: [180, 0, 0]}   # drag towards the right wall
      - {position: [0.55, -0.08, 0.55], rpy_deg: [180, 0, 0]}   # lift out
      - {position: [0.35, 0.45, 0.45], rpy_deg: [180, 0, 60]}   # drop-off on the left
    speed: 0.15
    dt: 0.06
solve:
  config: 0
  options:
    joint_margin_deg: 2.0
