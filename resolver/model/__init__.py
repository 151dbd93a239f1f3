"""The arm alone: geometry, kinematics, IK, the redundancy circle, joint functions and exact
joint-limit arcs. Imports nothing from the layers above (scene, path, problem, tools)."""
