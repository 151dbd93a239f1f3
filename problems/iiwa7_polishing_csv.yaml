schema_version: 1
name: iiwa7_polishing_csv
description: >-
  An iiwa 7 polishes a plate tilted 15° about the base y axis along a spiral read from a CSV
  file (quaternions stored scalar last, as the column names say). The plate is a convex mesh
  right under the polishing pad, so the tool and hand run 3 cm above it throughout.
arm:
  preset: iiwa7
  tool: {position: [0, 0, 0.10], rpy_deg: [0, 0, 0]}
  collision:
    tool_capsules:
      - {name: pad_holder, p0: [0, 0, 0], p1: [0, 0, 0.05], radius: 0.02}
scene:
  - type: mesh
    name: plate
    convex: true
    # A 0.40 x 0.40 x 0.03 m slab whose top face is the polished surface.
    vertices:
      - [-0.2, -0.2, -0.03]
      - [0.2, -0.2, -0.03]
      - [0.2, 0.2, -0.03]
      - [-0.2, 0.2, -0.03]
      - [-0.2, -0.2, 0.0]
      - [0.2, -0.2, 0.0]
      - [0.2, 0.2, 0.0]
      - [-0.2, 0.2, 0.0]
    faces:
      - [0, 2, 1]
      - [0, 3, 2]
      - [4, 5, 6]
      - [4, 6, 7]
      - [0, 1, 5]
      - [0, 5, 4]
      - [1, 2, 6]
      - [1, 6, 5]
      - [2, 3, 7]
      - [2, 7, 6]
      - [3, 0, 4]
      - [3, 4, 7]
    pose: {position: [0.55, 0.0, 0.25], rpy_deg: [0, 15, 0]}
task:
  csv:
    file: data/iiwa7_polishing_spiral.csv
    columns: t,x,y,z,qx,qy,qz,qw
solve:
  config: 0
