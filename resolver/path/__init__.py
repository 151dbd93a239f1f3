"""Paths: resolve a Cartesian path into a smooth joint trajectory, the exact check, the tracker.
Builds on :mod:`resolver.model` and :mod:`resolver.scene`."""
