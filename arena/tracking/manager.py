"""The per-robot track manager: one EKF per configured robot, poses out through a callback."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from arena.config import ArenaConfig, RobotConfig
from arena.model.ekf import EkfParams, RobotEkf, Verdict
from arena.model.fusion import Measurement, advance, fuse
from arena.model.types import CameraPose, OdometrySample, PoseSource, RobotPose

_LOGGER = logging.getLogger(__name__)

# A marker not heard of for this long counts as unseen: odometry-only poses are published then.
# Three frames at 30 fps; short enough that a hidden robot keeps moving on the map. "Heard" is
# on the input clock (the newest input's time when the camera pose came in), not the frame's
# capture time: a camera 100 ms behind must not make a robot in plain view look odometry-only.
UNSEEN_AFTER_S = 0.1
# pose_at() asks about one frame: only a camera pose of exactly that capture time counts.
_SAME_FRAME_S = 1e-6
# Several cameras' poses of one robot captured within this of the newest are one measurement
# (each carried to the newest capture time along the track's motion): 1.5 frames at 30 fps.
FUSE_WINDOW_S = 0.05


@dataclass(slots=True)
class TrackerStats:
    """Counters of what the tracker did with its inputs (for the operator console)."""

    camera_poses: int = 0
    odometry_samples: int = 0
    unknown_robot: int = 0
    verdicts: dict[str, int] = field(default_factory=dict)
    stale_events: int = 0


@dataclass(slots=True)
class _Track:
    """One robot's filter plus its bookkeeping."""

    robot: RobotConfig
    ekf: RobotEkf
    last_input_t: float = -math.inf
    stale: bool = False
    last_pose: RobotPose | None = None
    last_measured: CameraPose | None = None  # every camera's latest, fused
    camera_heard_t: float = -math.inf
    by_camera: dict[str, CameraPose] = field(default_factory=dict)  # each camera's latest


class Tracker:
    """Feeds camera poses and odometry into per-robot EKFs and reports each new pose."""

    def __init__(
        self,
        config: ArenaConfig,
        on_pose: Callable[[RobotPose], None],
        params: EkfParams | None = None,
        on_frame_pose: Callable[[RobotPose], None] | None = None,
    ) -> None:
        """Create one track per robot of `config`; `on_pose` receives every published pose,
        `on_frame_pose` the track at the capture time of each camera pose it accepted."""
        self._on_pose = on_pose
        self._on_frame_pose = on_frame_pose
        self._stale_after = config.tracking.stale_after_s
        params = params or EkfParams(gate_sigma=config.tracking.gate_sigma)
        self._params = params
        self._tracks = {
            r.name: _Track(r, RobotEkf(params, r.wheel_radius_m, r.wheel_distance_m))
            for r in config.robots
        }
        self.stats = TrackerStats()

    def add_camera_pose(self, measured: CameraPose) -> None:
        """Correct the robot's track with a camera pose; publish the corrected pose."""
        self.stats.camera_poses += 1
        track = self._input(measured.robot, measured.t)
        if track is None:
            return
        verdict = track.ekf.add_camera(
            measured.t, measured.pose, measured.sigma_xy, measured.sigma_yaw
        )
        self._count(verdict)
        if verdict in (Verdict.ACCEPTED, Verdict.INITIALISED, Verdict.REACQUIRED):
            if verdict is Verdict.REACQUIRED:
                track.by_camera.clear()  # the others' older poses are of a robot elsewhere
            previous = track.by_camera.get(measured.camera)
            if previous is None or measured.t >= previous.t:
                track.by_camera[measured.camera] = measured
            track.last_measured = self._fused(track)
            track.camera_heard_t = track.last_input_t
            self._publish(track, track.ekf.state.t)
            self._publish_frame_pose(track, measured.t)

    def add_odometry(self, sample: OdometrySample) -> None:
        """Predict the robot's track with wheel speeds; publish while its marker is unseen."""
        self.stats.odometry_samples += 1
        track = self._input(sample.robot, sample.t)
        if track is None:
            return
        verdict = track.ekf.add_odometry(sample.t, sample.omega_left, sample.omega_right)
        self._count(verdict)
        if verdict is Verdict.ACCEPTED and sample.t - track.camera_heard_t > UNSEEN_AFTER_S:
            self._publish(track, sample.t)

    def tick(self, now: float) -> None:
        """Mark tracks without any input for `stale_after_s` as stale (published once)."""
        for track in self._tracks.values():
            if track.stale or now - track.last_input_t <= self._stale_after:
                continue
            track.stale = True
            self.stats.stale_events += 1
            if track.last_pose is not None:
                last = track.last_pose
                stale = replace(last, t=now, stale=True)
                track.last_pose = stale
                self._emit(stale)

    def pose_at(self, robot: str, t: float) -> RobotPose | None:
        """The pose of `robot` at frame time t, or None when nothing is known about it then.

        `camera`/`fused` when a camera pose of exactly that time was accepted, `odometry` when
        only the wheels moved the estimate, None when unseen without odometry, unknown or stale.
        """
        track = self._tracks.get(robot)
        if track is None or track.stale:
            return None
        return self._pose(track, t, abs(t - track.ekf.last_camera_t) <= _SAME_FRAME_S)

    def _fused(self, track: _Track) -> CameraPose:
        """Every camera's latest pose of the robot near the newest one, as one pose at the
        newest capture time: each carried there along the track's motion, weighted by its
        expected error (arena.model.fusion). A camera that stopped seeing the robot drops out.
        """
        if len(track.by_camera) == 1:  # one camera sees the robot: nothing to fuse
            return next(iter(track.by_camera.values()))
        newest = max(track.by_camera.values(), key=lambda m: m.t)
        near = [m for m in track.by_camera.values() if newest.t - m.t <= FUSE_WINDOW_S]
        if len(near) == 1:
            return newest
        estimate = track.ekf.estimate(newest.t)
        v, w = (estimate.v, estimate.w) if estimate is not None else (0.0, 0.0)
        default_xy, default_yaw = self._params.camera_sigma_xy, self._params.camera_sigma_yaw
        fused = fuse(
            [
                Measurement(
                    advance(m.pose, v, w, newest.t - m.t),
                    m.sigma_xy or default_xy,
                    m.sigma_yaw or default_yaw,
                )
                for m in near
            ]
        )
        return replace(newest, pose=fused.pose, sigma_xy=fused.sigma_xy, sigma_yaw=fused.sigma_yaw)

    def robots(self) -> tuple[str, ...]:
        """Names of the tracked robots, in config order."""
        return tuple(self._tracks)

    def _input(self, robot: str, t: float) -> _Track | None:
        """The track an input belongs to (restarted if it was stale), or None for an unknown robot."""
        track = self._tracks.get(robot)
        if track is None:
            self.stats.unknown_robot += 1
            return None
        if track.stale:
            # After a silence this long the old belief is worthless: start over.
            track.ekf.reset()
            track.last_measured = None
            track.by_camera.clear()
            track.camera_heard_t = -math.inf
            track.stale = False
        track.last_input_t = max(track.last_input_t, t)
        return track

    def _pose(self, track: _Track, t: float, seen_recently: bool) -> RobotPose | None:
        """The publishable pose of a track at time t and its source, or None."""
        ekf = track.ekf
        if not ekf.initialised:
            return None
        odometry_live = t - ekf.last_odometry_t <= self._stale_after
        # The newest frame in the estimate (odometry may have carried it on since).
        seen = ekf.last_camera_t if math.isfinite(ekf.last_camera_t) else None
        name, marker = track.robot.name, track.robot.marker_id
        if seen_recently:
            source = PoseSource.FUSED if odometry_live else PoseSource.CAMERA
            measured = track.last_measured
            if source is PoseSource.CAMERA and measured and measured.t == seen:
                # Nothing to fuse with: publish what the camera measured, unsmoothed.
                return RobotPose(name, marker, measured.pose, t, source, seen_t=seen)
        elif odometry_live:
            source = PoseSource.ODOMETRY
        else:
            return None
        # Estimated only here: a camera pose alone is published as measured (most poses offline).
        estimate = ekf.estimate(t)
        assert estimate is not None, "an initialised filter has a belief at every time"
        return RobotPose(name, marker, estimate.pose, t, source, seen_t=seen)

    def _publish(self, track: _Track, t: float) -> None:
        pose = self._pose(track, t, t - track.camera_heard_t <= UNSEEN_AFTER_S)
        if pose is not None:
            track.last_pose = pose
            self._emit(pose)

    def _publish_frame_pose(self, track: _Track, t: float) -> None:
        """The track at camera capture time t, from the measurements up to t: what a robot's
        own video frame captured at t is drawn with. Published at once, with t in the past,
        unlike `_publish`'s pose carried on by odometry to the newest input, which a turn
        starting or stopping since that frame puts off by up to an odometry period's turn."""
        if self._on_frame_pose is None:
            return
        ekf = track.ekf
        estimate = ekf.filtered(t)
        if estimate is None:
            return
        live = t - ekf.last_odometry_t <= self._stale_after
        source = PoseSource.FUSED if live else PoseSource.CAMERA
        robot = track.robot
        pose = RobotPose(robot.name, robot.marker_id, estimate.pose, t, source, seen_t=t)
        self._emit(pose, self._on_frame_pose)

    def _emit(self, pose: RobotPose, to: Callable[[RobotPose], None] | None = None) -> None:
        """Hand a pose to the subscriber (`on_pose` unless `to`), containing its failures."""
        try:
            (to or self._on_pose)(pose)
        except Exception:
            # A broken subscriber must not break tracking of the next frame.
            _LOGGER.exception("pose callback failed for %s", pose.robot)

    def _count(self, verdict: Verdict) -> None:
        self.stats.verdicts[verdict.value] = self.stats.verdicts.get(verdict.value, 0) + 1
