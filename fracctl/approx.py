"""Oustaloup and Matsuda approximations of s^alpha: :mod:`fracctl.fotf.approximations`."""

from __future__ import annotations

from .fotf.approximations import *  # noqa: F403
from .fotf.approximations import __all__  # noqa: F401
