"""Problem files: an arm, a scene and a task in YAML (or JSON), validated field by field.

A problem file reads::

    schema_version: 1
    name: table_wiping
    description: Wipe a table under a shelf; the elbow must stay below the shelf.
    arm: {preset: iiwa14, upper_deg: {6: 90}}          # or d_bs, d_se, d_ew, d_wf, signs, ...
    scene:
      - {type: box, name: shelf, size: [0.6, 1.2, 0.02],
         pose: {position: [0.6, 0, 0.9], rpy_deg: [0, 0, 0]}}
    task:
      line: {start: {position: [0.5, -0.3, 0.3], rpy_deg: [180, 0, 0]},
             end: {position: [0.5, 0.3, 0.3], rpy_deg: [180, 0, 0]},
             speed: 0.1, samples: 200}
    solve: {config: auto, options: {preference: elbow_up}}
    expect: {status: solved}

Units are m, s and degrees (only in keys that end in ``_deg``, ``_deg_s`` or ``_deg_s2``).
A pose is one of ``matrix`` (4×4 rows), ``position`` + ``quat`` + ``order`` (``wxyz`` or
``xyzw``: a quaternion is never read without its order) or ``position`` + ``rpy_deg`` (fixed-axis
roll, pitch, yaw about x, y, z). The task is one of ``waypoints`` (poses with times ``t``),
``line``, ``arc``, ``via`` or ``csv``; see :mod:`resolver.problem.tasks`.

Every mistake is reported with the path of the field at fault and what was expected, e.g.
``task.waypoints[12].quat: needs 4 numbers, got 3``, all of them at once in one
:class:`ProblemError`. Poses the arm cannot reach are not mistakes in the file: they are found
by :meth:`Problem.solve`.
"""
