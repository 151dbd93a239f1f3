schema_version: 1
name: window_mesh_fixture
description: >-
  The window between two walls, with the walls given as a fixture mesh from an STL file in mm
  (data/window_walls_mm.stl: two closed boxes, 384 triangles, one non-convex solid). Distances
  to the mesh are exact (coal), so the certified arcs are those of the box version.
arm:
  preset: iiwa7
scene:
  - type: mesh
    name: walls
    file: data/window_walls_mm.stl
    scale: 0.001                                                  # the file is in mm
task:
  line:
    start: {position: [0.66, -0.10, 0.45], rpy_deg: [0, 90, 0]}   # tool z along base +x
    end: {position: [0.80, 0.10, 0.45], rpy_deg: [0, 90, 0]}
    speed: 0.1
    samples: 150
solve:
  config: 6
