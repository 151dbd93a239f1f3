schema_version: 1
name: tilted_mount_urdf_offsets
description: >-
  An arm read from a URDF (problems/data/offset_rotated.urdf) whose base link is turned and
  shifted (mounted tilted, 0.8 m up) and whose joint zeros sit away from the model's straight-up
  pose on joints 2 to 6, so Arm.from_urdf gives it a base transform and zero offsets. Poses,
  the lamp and q_start_deg are in the URDF's world frame and joint values: resolve solves in
  the arm's model frame and maps the trajectory back (joint 4 at 140° is 3.54 rad in the model,
  past π). The hand moves out 19 cm and back, orientation fixed, while a lamp hangs where the
  forearm would pass with the elbow held: the elbow swings about 70° around it.
arm:
  urdf: data/offset_rotated.urdf
  tip_link: tool0
scene:
  - {type: sphere, name: lamp, radius: 0.05, center: [0.661, -0.213, 1.242]}
task:
  via:
    points:
      - matrix:   # fk(q_start)
            - [0.9050472202716708, 0.10384294170004978, 0.41243929557887915, 0.6252817704785977]
            - [0.3625300124809123, -0.695440194155198, -0.6204312422855336, -0.5845277603062011]
            - [0.22239945847306258, 0.7110411941740513, -0.6670523975359264, 1.0955653153591027]
            - [0.0, 0.0, 0.0, 1.0]
      - matrix:
            - [0.9050472202716708, 0.10384294170004978, 0.41243929557887915, 0.7752817704785977]
            - [0.3625300124809123, -0.695440194155198, -0.6204312422855336, -0.48452776030620115]
            - [0.22239945847306258, 0.7110411941740513, -0.6670523975359264, 1.0455653153591027]
            - [0.0, 0.0, 0.0, 1.0]
      - matrix:
            - [0.9050472202716708, 0.10384294170004978, 0.41243929557887915, 0.6252817704785977]
            - [0.3625300124809123, -0.695440194155198, -0.6204312422855336, -0.5845277603062011]
            - [0.22239945847306258, 0.7110411941740513, -0.6670523975359264, 1.0955653153591027]
            - [0.0, 0.0, 0.0, 1.0]
    speed: 0.1
    dt: 0.05
solve:
  config: auto
  q_start_deg: [20, -70, 30, 140, 35, 80, 15]
