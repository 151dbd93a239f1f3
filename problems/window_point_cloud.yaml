schema_version: 1
name: window_point_cloud
description: >-
  The window between two walls, seen by a depth camera: data/window_walls_scan.npy holds
  4,364 points (3 cm grid on the walls' surfaces, 2 mm noise), each counted as a sphere of
  12 mm. The window narrows by the radius and the noise, and the elbow still finds its way.
arm:
  preset: iiwa7
scene:
  - type: point_cloud
    name: scan
    file: data/window_walls_scan.npy
    radius: 0.012
task:
  line:
    start: {position: [0.66, -0.10, 0.45], rpy_deg: [0, 90, 0]}   # tool z along base +x
    end: {position: [0.80, 0.10, 0.45], rpy_deg: [0, 90, 0]}
    speed: 0.1
    samples: 150
solve:
  config: 6
