"""The floor-marker map: floor markers at places nobody measured, mapped from the cameras' views.

A map marker lies flat on the floor (z = 0); its pose is (x, y, yaw), yaw the angle from world +x
to the marker's printed left->right edge. The map is one least-squares bundle adjustment over
every view (one camera's floor-marker corners, averaged over a few frames): each view's pose
(6 parameters) and each map marker's floor pose (3) are estimated together so that every corner
reprojects onto its detection. The frame markers (the origin marker or the four corners), whose
world corners are known, anchor it: they fix where the world is; the map markers, spread over the
image, pin each camera's tilt and height far better than one small marker alone does. A map
marker counts mostly by the mean of its corners (see MAPPED_CENTRE_WEIGHT), its corners only
enough to give its yaw.

Residuals are reprojection errors in pixels, measured in the undistorted image (the detections
are undistorted once, each residual scaled by the focal length), so the loop is plain numpy; the
Jacobian is sparse (a corner depends on its view and its marker only) and the loss is robust
(a corner a hand half covers counts less). An observation (one marker in one view) that stays
far off after the fit (a marker bumped while mapping) is dropped and the fit is run again.

Placing a camera: `extrinsics_from_floor` solves one PnP over all corners of all known floor
markers it sees, leaving out a mapped marker that disagrees with the others (moved since the
map was made), then refines the pose with the mapped markers weighted as in the adjustment.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from arena.model.geometry import (
    RigidTransform,
    intersect_rays_with_plane,
    marker_object_points,
    pose_from_corners,
    undistort_to_normalized,
)
from arena.model.types import wrap_angle
from arena.vision.camera_model import CameraModel

if TYPE_CHECKING:
    from scipy.sparse import lil_matrix

Layout = Mapping[int, np.ndarray]  # marker id -> (4, 3) world corners TL, TR, BR, BL

# Residuals (pixels) beyond this count less in the adjustment.
_ROBUST_SCALE_PX = 1.0
# An observation whose corners stay further off than this (RMS pixels) after the fit, and
# several times the typical one, is dropped (a marker bumped or half covered while mapping).
OUTLIER_PX = 2.0
_OUTLIER_RATIO = 4.0
# The adjustment's bound on residual evaluations (a few dozen suffice from the initial poses).
_MAX_EVALUATIONS = 500
# A map marker's detected corners carry a small bias that differs from corner to corner, the same
# way at opposite corners (up to ~0.4 px far from the image centre on the rendered scenes: the
# square is seen as a slight rhombus), which the mean of its corners does not have. So a map
# marker counts by the mean of its corners (what ties views that share it) and by its corners at
# a lower weight: its shape still helps pin a camera's tilt, and gives its yaw, without
# outweighing the frame's markers, which count by their corners (they define the world). 0.3:
# on the rendered benchmark scene the map is 0.24 mm off at most (0.46 mm at 1.0), and with
# unbiased noise it loses little (0.20 mm RMS against 0.18 at 1.0; 0.33 at 0.1).
MAPPED_CORNER_WEIGHT = 0.3
MAPPED_CENTRE_WEIGHT = 2.0
# How many observations the adjustment drops at most before it gives up.
_MAX_DROPS = 16


class FloorMapError(ValueError):
    """The views do not give a map (no frame marker seen, nothing ties a view to it)."""


@dataclass(frozen=True)
class MappedMarker:
    """One map marker's floor pose, its printed side and how many views saw it."""

    marker_id: int
    x: float
    y: float
    yaw: float
    size_m: float
    views: int = 1

    def corners(self) -> np.ndarray:
        """Its world corners (4, 3): TL, TR, BR, BL of the printed marker."""
        return _marker_corners(np.array([self.x, self.y, self.yaw]), self.size_m)


@dataclass(frozen=True)
class FloorMap:
    """The mapped markers of one world frame (`frame`: what it was made in, see frame_key)."""

    frame: str
    markers: tuple[MappedMarker, ...]
    residual_px: float  # RMS reprojection residual of the adjustment
    views: int
    created: float  # Unix time
    dropped: tuple[tuple[str, int], ...] = ()  # (view, marker) observations left out

    def layout(self) -> dict[int, np.ndarray]:
        """World corners of every mapped marker."""
        return {m.marker_id: m.corners() for m in self.markers}

    def marker(self, marker_id: int) -> MappedMarker | None:
        """The mapped marker with this id, or None."""
        return next((m for m in self.markers if m.marker_id == marker_id), None)


@dataclass(frozen=True)
class MapView:
    """What one camera saw of the floor markers: pixel corners (4, 2) by id, averaged."""

    name: str
    model: CameraModel
    corners: Mapping[int, np.ndarray]


@dataclass(frozen=True)
class FloorFix:
    """A camera placed by its floor markers: extrinsics, RMS pixels, which markers it used."""

    world_to_camera: RigidTransform
    reprojection_px: float
    used: tuple[int, ...]
    outliers: tuple[int, ...] = ()  # known markers seen but left out (they disagree)
    per_marker_px: Mapping[int, float] = field(default_factory=dict)


def _marker_corners(pose: np.ndarray, size: float) -> np.ndarray:
    """(4, 3) world corners of a floor marker at pose (x, y, yaw)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local = marker_object_points(size)
    xy = local[:, :2] @ np.array([[c, s], [-s, c]]) + pose[:2]
    return np.column_stack([xy, np.zeros(4)])


def _batch_corners(poses: np.ndarray, size: float) -> np.ndarray:
    """(M, 4, 3) world corners of M floor markers at poses (M, 3)."""
    local = marker_object_points(size)[:, :2]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = local[None, :, 0] * c[:, None] - local[None, :, 1] * s[:, None] + poses[:, None, 0]
    y = local[None, :, 0] * s[:, None] + local[None, :, 1] * c[:, None] + poses[:, None, 1]
    return np.stack([x, y, np.zeros_like(x)], axis=2)


def _rotations(rvecs: np.ndarray) -> np.ndarray:
    """Rodrigues vectors (N, 3) -> rotation matrices (N, 3, 3)."""
    theta = np.linalg.norm(rvecs, axis=1)
    small = theta < 1e-12
    axis = rvecs / np.where(small, 1.0, theta)[:, None]
    k = np.zeros((len(rvecs), 3, 3))
    k[:, 0, 1], k[:, 0, 2] = -axis[:, 2], axis[:, 1]
    k[:, 1, 0], k[:, 1, 2] = axis[:, 2], -axis[:, 0]
    k[:, 2, 0], k[:, 2, 1] = -axis[:, 1], axis[:, 0]
    sin, cos = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    rotations: np.ndarray = np.eye(3) + sin * k + (1 - cos) * (k @ k)
    return rotations


def floor_pose(world: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of a floor marker from its (4, 3) world corners."""
    pose = pose_from_corners(world)  # yaw of the marker's +y
    return np.array([pose.x, pose.y, wrap_angle(pose.yaw - math.pi / 2)])


def solve_pnp(
    corners: Mapping[int, np.ndarray], layout: Layout, model: CameraModel
) -> tuple[RigidTransform, dict[int, float]]:
    """One PnP over all corners of the markers in both `corners` (pixels) and `layout` (world):
    planar IPPE, then Levenberg–Marquardt; with each marker's RMS reprojection error (pixels)."""
    ids = sorted(set(corners) & set(layout))
    if not ids:
        raise FloorMapError("no known floor marker in view")
    obj = np.vstack([layout[i] for i in ids]).astype(np.float64)
    img = np.vstack([corners[i] for i in ids]).astype(np.float64)
    # IPPE_SQUARE needs the canonical square layout: a lone marker's corners in its own frame.
    if len(ids) == 1:
        local = marker_object_points(float(np.linalg.norm(obj[1] - obj[0])))
        ok, rvec, tvec = cv2.solvePnP(
            local, img, model.matrix, model.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        if ok:
            marker = RigidTransform.from_rvec_tvec(rvec, tvec)
            # The marker's own frame -> world is a floor pose: compose to world -> camera.
            pose = floor_pose(obj)
            c, s = math.cos(pose[2]), math.sin(pose[2])
            to_world = RigidTransform(
                np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]),
                np.array([pose[0], pose[1], 0.0]),
            )
            rvec, tvec = marker.compose(to_world.inverse()).rvec_tvec()
    else:
        ok, rvec, tvec = cv2.solvePnP(obj, img, model.matrix, model.dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise FloorMapError("solvePnP failed on the floor markers")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, model.matrix, model.dist, rvec, tvec)
    projected, _ = cv2.projectPoints(obj, rvec, tvec, model.matrix, model.dist)
    errors = np.sum((projected.reshape(-1, 4, 2) - img.reshape(-1, 4, 2)) ** 2, axis=2)
    per_marker = {i: float(np.sqrt(np.mean(e))) for i, e in zip(ids, errors, strict=True)}
    return RigidTransform.from_rvec_tvec(rvec, tvec), per_marker


def _rms(per_marker: Mapping[int, float], ids: Iterable[int]) -> float:
    values = [per_marker[i] ** 2 for i in ids]
    return math.sqrt(sum(values) / len(values)) if values else 0.0


def extrinsics_from_floor(
    corners: Mapping[int, np.ndarray],
    layout: Layout,
    model: CameraModel,
    trusted: Iterable[int] = (),
    outlier_px: float = OUTLIER_PX,
) -> FloorFix:
    """Place a camera by every known floor marker it sees (`corners`: pixel corners by id,
    `layout`: world corners by id). A marker that disagrees with the others (its corners more
    than `outlier_px` RMS off where the rest put it) is left out, the worst first; `trusted`
    markers (the frame's own) are never left out."""
    keep = sorted(set(corners) & set(layout))
    trust = set(trusted)
    outliers: list[int] = []
    transform, per_marker = solve_pnp(corners, layout, model)
    while len(keep) > 1 and max(per_marker.values()) > outlier_px:
        # Leave each candidate out in turn: the one whose absence fits the rest best goes.
        best: tuple[float, int, RigidTransform, dict[int, float]] | None = None
        for candidate in (i for i in keep if i not in trust):
            rest = {i: corners[i] for i in keep if i != candidate}
            moved, errors = solve_pnp(rest, layout, model)
            score = _rms(errors, rest)
            if best is None or score < best[0]:
                best = (score, candidate, moved, errors)
        if best is None:
            break
        _, dropped, moved, errors = best
        # Is it off under the others' fit (not merely the one that pulled the fit less)?
        if _reprojection(moved, layout[dropped], corners[dropped], model) <= outlier_px:
            break
        outliers.append(dropped)
        keep.remove(dropped)
        transform, per_marker = moved, errors
    if len(keep) > 1 and any(i not in trust for i in keep):
        transform = _weighted_refine(transform, corners, layout, model, keep, trust)
    return FloorFix(
        transform, _rms(per_marker, keep), tuple(keep), tuple(sorted(outliers)), per_marker
    )


def _weighted_refine(
    transform: RigidTransform,
    corners: Mapping[int, np.ndarray],
    layout: Layout,
    model: CameraModel,
    ids: Sequence[int],
    trusted: set[int],
) -> RigidTransform:
    """The camera pose refined with the mapped markers weighted as in the adjustment: mostly by
    the mean of their corners (free of the corners' opposite biases), the frame's markers by
    their corners."""
    from scipy.optimize import least_squares  # imported when it is needed: slow to import

    obj = np.stack([layout[i] for i in ids])  # (M, 4, 3)
    img = np.stack([corners[i] for i in ids])  # (M, 4, 2)
    mapped = np.array([i not in trusted for i in ids])
    weights = np.where(mapped, MAPPED_CORNER_WEIGHT, 1.0)
    centre_weights = np.where(mapped, MAPPED_CENTRE_WEIGHT, 0.0)

    def residuals(params: np.ndarray) -> np.ndarray:
        projected, _ = cv2.projectPoints(
            obj.reshape(-1, 3), params[:3], params[3:], model.matrix, model.dist
        )
        error = projected.reshape(-1, 4, 2) - img
        return np.concatenate(
            [
                (error.reshape(-1, 8) * weights[:, None]).ravel(),
                (error.mean(axis=1) * centre_weights[:, None]).ravel(),
            ]
        )

    rvec, tvec = transform.rvec_tvec()
    fit = least_squares(residuals, np.concatenate([rvec, tvec]), method="lm", max_nfev=200)
    return RigidTransform.from_rvec_tvec(fit.x[:3], fit.x[3:])


def _reprojection(
    world_to_camera: RigidTransform, world: np.ndarray, pixels: np.ndarray, model: CameraModel
) -> float:
    """RMS pixel distance between `world` corners projected and their detections."""
    rvec, tvec = world_to_camera.rvec_tvec()
    projected, _ = cv2.projectPoints(world, rvec, tvec, model.matrix, model.dist)
    return float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - pixels) ** 2, axis=1))))


@dataclass
class _Problem:
    """The adjustment's observations, flattened: view and marker index of each, normalized
    corners, and each view's focal length (pixels per normalized unit)."""

    view_of: np.ndarray  # (O,)
    marker_of: np.ndarray  # (O,) index into the map markers, -1 for an anchor
    anchor_corners: np.ndarray  # (O, 4, 3), used where marker_of == -1
    observed: np.ndarray  # (O, 4, 2) normalized image coordinates
    focal: np.ndarray  # (O,)
    names: list[tuple[str, int]]  # (view name, marker id) of each observation


def _initial_poses(
    views: Sequence[MapView], anchors: Layout, map_ids: Sequence[int], size_m: float
) -> tuple[dict[int, RigidTransform], dict[int, np.ndarray]]:
    """Views placed by markers already known, markers placed by views already placed, in turn,
    from the anchors outwards; a median over the views that placed a marker at once."""
    known: dict[int, np.ndarray] = {i: np.asarray(c, dtype=np.float64) for i, c in anchors.items()}
    poses: dict[int, RigidTransform] = {}
    wanted = set(map_ids)
    while True:
        progress = False
        for index, view in enumerate(views):
            if index in poses or not set(view.corners) & set(known):
                continue
            poses[index] = extrinsics_from_floor(
                view.corners, known, view.model, anchors
            ).world_to_camera
            progress = True
        placed: dict[int, list[np.ndarray]] = {}
        for index, transform in poses.items():
            view = views[index]
            for marker_id in (i for i in view.corners if i in wanted and i not in known):
                normalized = undistort_to_normalized(
                    view.corners[marker_id], view.model.matrix, view.model.dist
                )
                world = intersect_rays_with_plane(normalized, transform, 0.0)
                if np.all(np.isfinite(world)):
                    placed.setdefault(marker_id, []).append(floor_pose(world))
        for marker_id, found in placed.items():
            stack = np.array(found)
            yaw = math.atan2(np.median(np.sin(stack[:, 2])), np.median(np.cos(stack[:, 2])))
            pose = np.array([np.median(stack[:, 0]), np.median(stack[:, 1]), yaw])
            known[marker_id] = _marker_corners(pose, size_m)
            progress = True
        if not progress:
            break
    return poses, {i: floor_pose(known[i]) for i in map_ids if i in known}


def _problem(
    views: Sequence[MapView],
    view_index: Sequence[int],
    anchors: Layout,
    marker_index: Mapping[int, int],
    skip: set[tuple[str, int]],
) -> _Problem:
    view_of, marker_of, anchor_corners, observed, focal, names = [], [], [], [], [], []
    for v, index in enumerate(view_index):
        view = views[index]
        f = float(np.sqrt(view.model.matrix[0, 0] * view.model.matrix[1, 1]))
        for marker_id in sorted(view.corners):
            if (view.name, marker_id) in skip:
                continue
            if marker_id in anchors:
                marker_of.append(-1)
                anchor_corners.append(np.asarray(anchors[marker_id], dtype=np.float64))
            elif marker_id in marker_index:
                marker_of.append(marker_index[marker_id])
                anchor_corners.append(np.zeros((4, 3)))
            else:
                continue
            view_of.append(v)
            observed.append(
                undistort_to_normalized(view.corners[marker_id], view.model.matrix, view.model.dist)
            )
            focal.append(f)
            names.append((view.name, marker_id))
    return _Problem(
        np.array(view_of, dtype=np.intp),
        np.array(marker_of, dtype=np.intp),
        np.array(anchor_corners).reshape(-1, 4, 3),
        np.array(observed).reshape(-1, 4, 2),
        np.array(focal),
        names,
    )


def _residuals(
    params: np.ndarray, problem: _Problem, views: int, size_m: float, raw: bool = False
) -> np.ndarray:
    """(O * 10,) pixel-scaled reprojection errors in the undistorted image, per observation its
    four corners and then the mean of its corners, weighted (`raw`: (O, 8) corners unweighted)."""
    cams = params[: 6 * views].reshape(views, 6)
    markers = params[6 * views :].reshape(-1, 3)
    world = problem.anchor_corners.copy()
    mapped = problem.marker_of >= 0
    if np.any(mapped):
        world[mapped] = _batch_corners(markers[problem.marker_of[mapped]], size_m)
    rotations = _rotations(cams[:, :3])[problem.view_of]  # (O, 3, 3)
    camera = np.einsum("oij,okj->oki", rotations, world) + cams[problem.view_of, None, 3:]
    depth = camera[..., 2:3]
    projected = camera[..., :2] / np.where(np.abs(depth) < 1e-9, 1e-9, depth)
    residual = (projected - problem.observed) * problem.focal[:, None, None]  # (O, 4, 2)
    if raw:
        corners: np.ndarray = residual.reshape(-1, 8)
        return corners
    weights = np.where(mapped, MAPPED_CORNER_WEIGHT, 1.0)
    centre = np.where(mapped, MAPPED_CENTRE_WEIGHT, 0.0)[:, None] * residual.mean(axis=1)
    flat: np.ndarray = np.concatenate(
        [residual.reshape(-1, 8) * weights[:, None], centre], axis=1
    ).reshape(-1)
    return flat


def _sparsity(problem: _Problem, views: int, markers: int) -> lil_matrix:
    """Which parameters each residual depends on: its view's six and its marker's three."""
    from scipy.sparse import lil_matrix  # imported when a map is made: slow to import

    count = len(problem.view_of)
    sparsity = lil_matrix((count * 10, views * 6 + markers * 3), dtype=np.int8)
    for o in range(count):
        rows = slice(10 * o, 10 * o + 10)
        v = int(problem.view_of[o])
        sparsity[rows, 6 * v : 6 * v + 6] = 1
        m = int(problem.marker_of[o])
        if m >= 0:
            sparsity[rows, 6 * views + 3 * m : 6 * views + 3 * m + 3] = 1
    return sparsity


def build_map(
    views: Sequence[MapView],
    anchors: Layout,
    map_ids: Sequence[int],
    size_m: float,
    frame: str,
    created: float,
) -> FloorMap:
    """Map the markers `map_ids` (printed side `size_m`) from `views`, anchored by the frame
    markers' known world corners `anchors`. Markers no view ties to the anchors are left out
    of the map; FloorMapError when none is left."""
    from scipy.optimize import least_squares  # imported when a map is made: slow to import

    if not any(set(v.corners) & set(anchors) for v in views):
        raise FloorMapError("no view sees a marker of the world frame")
    poses, initial = _initial_poses(views, anchors, map_ids, size_m)
    if not initial:
        raise FloorMapError("no map marker is seen by a camera that sees a known floor marker")
    view_index = sorted(poses)
    ids = sorted(initial)
    marker_index = {marker_id: k for k, marker_id in enumerate(ids)}
    x = np.concatenate(
        [np.concatenate(poses[i].rvec_tvec()) for i in view_index]
        + [initial[marker_id] for marker_id in ids]
    )
    skip: set[tuple[str, int]] = set()
    for _ in range(_MAX_DROPS + 1):
        problem = _problem(views, view_index, anchors, marker_index, skip)
        fit = least_squares(
            _residuals,
            x,
            jac_sparsity=_sparsity(problem, len(view_index), len(ids)),
            loss="soft_l1",
            f_scale=_ROBUST_SCALE_PX,
            x_scale="jac",
            max_nfev=_MAX_EVALUATIONS,
            args=(problem, len(view_index), size_m),
        )
        x = fit.x
        corners = _residuals(fit.x, problem, len(view_index), size_m, raw=True)
        per_obs = np.sqrt(np.mean(corners**2, axis=1))
        worst = int(np.argmax(per_obs))
        typical = float(np.median(per_obs))
        if per_obs[worst] <= max(OUTLIER_PX, _OUTLIER_RATIO * typical):
            break
        skip.add(problem.names[worst])
    residual = _residuals(x, problem, len(view_index), size_m, raw=True)
    markers = x[6 * len(view_index) :].reshape(-1, 3)
    seen = {marker_id: 0 for marker_id in ids}
    for _, marker_id in problem.names:
        if marker_id in seen:
            seen[marker_id] += 1
    mapped = tuple(
        MappedMarker(
            marker_id,
            float(markers[k, 0]),
            float(markers[k, 1]),
            wrap_angle(float(markers[k, 2])),
            size_m,
            seen[marker_id],
        )
        for k, marker_id in enumerate(ids)
        if seen[marker_id] > 0
    )
    if not mapped:
        raise FloorMapError("every map marker's observations disagreed with the rest")
    return FloorMap(
        frame=frame,
        markers=mapped,
        residual_px=float(np.sqrt(np.mean(residual**2))),
        views=len(view_index),
        created=created,
        dropped=tuple(sorted(skip)),
    )


def average_corners(
    frames: Sequence[Mapping[int, np.ndarray]], max_px: float = 1.5
) -> tuple[dict[int, np.ndarray], int]:
    """Each marker's corners averaged over the frames that saw it, a frame more than `max_px`
    off the marker's median corners left out (a hand over it, a bad detection); and how many
    frames had none of their markers left out."""
    by_id: dict[int, list[tuple[int, np.ndarray]]] = {}
    for index, frame in enumerate(frames):
        for marker_id, corners in frame.items():
            by_id.setdefault(marker_id, []).append((index, np.asarray(corners, dtype=np.float64)))
    averaged = {}
    rejected: set[int] = set()
    for marker_id, seen in by_id.items():
        stack = np.stack([corners for _, corners in seen])
        median = np.median(stack, axis=0)
        deviation = np.max(np.linalg.norm(stack - median, axis=2), axis=1)
        keep = deviation <= max(max_px, float(np.min(deviation)))
        averaged[marker_id] = stack[keep].mean(axis=0)
        rejected.update(index for (index, _), kept in zip(seen, keep, strict=True) if not kept)
    return averaged, len(frames) - len(rejected)
