"""Robot tracking: per-robot EKFs fusing camera poses with wheel odometry."""

from __future__ import annotations

from arena.tracking.manager import UNSEEN_AFTER_S, Tracker, TrackerStats

__all__ = ["UNSEEN_AFTER_S", "Tracker", "TrackerStats"]
