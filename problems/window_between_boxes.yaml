schema_version: 1
name: window_between_boxes
description: >-
  An iiwa 7 reaches through a 0.32 m wide vertical window between two walls (boxes) and moves
  its hand diagonally on the far side. The elbow sits right at the walls, so only elbow
  positions close to the window's vertical mid-plane keep the upper arm and forearm clear.
arm:
  preset: iiwa7
scene:
  - type: box
    name: left_wall
    size: [0.06, 0.64, 1.2]
    pose: {position: [0.39, 0.48, 0.6], rpy_deg: [0, 0, 0]}    # y from 0.16 to 0.80 m
  - type: box
    name: right_wall
    size: [0.06, 0.64, 1.2]
    pose: {position: [0.39, -0.48, 0.6], rpy_deg: [0, 0, 0]}   # y from -0.80 to -0.16 m
task:
  line:
    start: {position: [0.66, -0.10, 0.45], rpy_deg: [0, 90, 0]}   # tool z along base +x
    end: {position: [0.80, 0.10, 0.45], rpy_deg: [0, 90, 0]}
    speed: 0.1
    samples: 150
solve:
  config: 6
