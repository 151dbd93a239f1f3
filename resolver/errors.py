"""Typed exceptions raised by resolver.

Every error derives from :class:`ResolverError`, itself a :class:`ValueError`, so callers can
catch one class. Messages name the field, the value received and what was expected.
"""

from __future__ import annotations


class ResolverError(ValueError):
    """Base class of every error raised by resolver."""


class InvalidInput(ResolverError):
    """An argument has the wrong shape, type or value (NaN, non-orthonormal rotation, ...)."""


class Unreachable(ResolverError):
    """A pose cannot be reached by the arm at all: the wrist is too far from or too close to the
    shoulder, whatever the redundancy angle."""


class Infeasible(ResolverError):
    """A pose or path is reachable, but no redundancy angle satisfies the constraints."""
