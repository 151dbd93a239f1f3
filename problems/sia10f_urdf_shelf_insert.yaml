schema_version: 1
name: sia10f_urdf_shelf_insert
description: >-
  A 7-axis arm read from a URDF (problems/data/sia10f_like.urdf: a Yaskawa SIA10F-like chain
  whose joints turn about z, y, z, -y, -z, -y, -z, with 0.36 m links), not from a preset. It
  pushes a part straight into a shelf compartment and back out, the hand horizontal, while a
  post stands beside the approach. Arm.from_urdf finds the SRS structure, the axis signs and
  the limits; resolve picks the configuration and an α profile that keeps every joint within
  its limits (joint 6 runs along its 110° limit) and the arm about 10 cm clear of the boards
  and the post.
arm:
  urdf: data/sia10f_like.urdf
  tip_link: flange
  tool: {position: [0, 0, 0.10], rpy_deg: [0, 0, 0]}
  collision:
    tool_capsules:
      - {name: gripper, p0: [0, 0, 0], p1: [0, 0, 0.10], radius: 0.03}
scene:
  - type: box
    name: top_board
    size: [0.40, 0.80, 0.03]
    pose: {position: [0.85, 0, 0.78], rpy_deg: [0, 0, 0]}
  - type: box
    name: bottom_board
    size: [0.40, 0.80, 0.03]
    pose: {position: [0.85, 0, 0.42], rpy_deg: [0, 0, 0]}
  - type: cylinder
    name: post
    radius: 0.05
    length: 1.2
    pose: {position: [0.45, -0.40, 0.6], rpy_deg: [0, 0, 0]}
task:
  via:
    points:
      - {position: [0.45, 0.0, 0.60], rpy_deg: [0, 90, 0]}
      - {position: [0.80, 0.0, 0.60], rpy_deg: [0, 90, 0]}
      - {position: [0.45, 0.0, 0.60], rpy_deg: [0, 90, 0]}
    speed: 0.1
    dt: 0.05
solve:
  config: auto
