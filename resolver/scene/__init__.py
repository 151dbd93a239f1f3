"""Obstacles and clearance: shapes, closed-form distances, the Scene, certified obstacle arcs.
Builds on :mod:`resolver.model`; imports nothing from path, problem or tools."""
