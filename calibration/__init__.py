"""Calibration and printables toolkit: capture views, calibrate cameras, print markers and boards."""

from __future__ import annotations
