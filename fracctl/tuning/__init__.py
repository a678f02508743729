"""Gain tuning under the stability constraint (the engine behind :func:`fracctl.tune`)."""

from __future__ import annotations
