schema_version: 1
name: iiwa14_handover_from_home
description: >-
  An iiwa 14 starts from known joint values (solve.q_start_deg, whose forward kinematics is the
  first waypoint, given as a matrix) and lifts a part to a person standing to its front left
  (a cylinder), turning the hand from pointing down to pointing at the person. Sparse,
  hand-written waypoints with quaternions in wxyz order, eased in and out.
arm:
  preset: iiwa14
scene:
  - {type: cylinder, name: person, radius: 0.20, length: 1.70,
     pose: {position: [0.95, 0.55, 0.85], rpy_deg: [0, 0, 0]}}
task:
  waypoints:
    - t: 0.0
      matrix:   # fk(q_start)
        - [-0.984807753012208, -0.17364817766693033, 1.6653345369377348e-16, 0.6070167458359625]
        - [-0.1736481776669303, 0.984807753012208, 4.163336342344337e-17, 0.10703343003273295]
        - [-2.220446049250313e-16, 0.0, -0.9999999999999999, 0.35573866610997074]
        - [0.0, 0.0, 0.0, 1.0]
    - {t: 0.5, position: [0.6060, 0.1112, 0.3684], quat: [0.012978, -0.089472, 0.995899, 0.003478], order: wxyz}
    - {t: 1.0, position: [0.6032, 0.1233, 0.4056], quat: [0.051007, -0.096165, 0.993964, 0.013667], order: wxyz}
    - {t: 1.5, position: [0.5987, 0.1426, 0.4636], quat: [0.111308, -0.106492, 0.987614, 0.029825], order: wxyz}
    - {t: 2.0, position: [0.5928, 0.1678, 0.5359], quat: [0.189182, -0.119297, 0.973349, 0.050691], order: wxyz}
    - {t: 2.5, position: [0.5859, 0.1971, 0.6124], quat: [0.278194, -0.133171, 0.948323, 0.074542], order: wxyz}
    - {t: 3.0, position: [0.5785, 0.2285, 0.6829], quat: [0.370812, -0.146676, 0.911653, 0.099359], order: wxyz}
    - {t: 3.5, position: [0.5711, 0.2600, 0.7403], quat: [0.459455, -0.158610, 0.865210, 0.123111], order: wxyz}
    - {t: 4.0, position: [0.5643, 0.2893, 0.7830], quat: [0.537642, -0.168201, 0.813570, 0.144061], order: wxyz}
    - {t: 4.5, position: [0.5583, 0.3144, 0.8131], quat: [0.600814, -0.175191, 0.763160, 0.160988], order: wxyz}
    - {t: 5.0, position: [0.5538, 0.3337, 0.8336], quat: [0.646512, -0.179741, 0.720906, 0.173232], order: wxyz}
    - {t: 5.5, position: [0.5510, 0.3459, 0.8459], quat: [0.673911, -0.182230, 0.692841, 0.180574], order: wxyz}
    - {t: 6.0, position: [0.5500, 0.3500, 0.8500], rpy_deg: [0, 90, 30]}   # hand-over pose
solve:
  q_start_deg: [10, 40, 0, -80, 0, 60, 0]
