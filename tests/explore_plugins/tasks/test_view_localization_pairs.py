"""Pose pairs on a finite view set (a viewpoint graph): ``enumerate_pairs`` keeps exactly the pairs
that the paper's sampler's acceptance rule keeps (checked pair by pair against a plain loop), with
the sampler's labels, and a pair built on a ray back from the point of focus gives the true
relative pose. And the localizer's depth check: depth scans fit best at the true relative pose."""

import math

import numpy as np

from core.testing.room_backend import SyntheticRoomBackend
from core.types import CameraSpec, MotionSpec, Pose
from explore_plugins.tasks.scene_views import ViewSet
from explore_plugins.tasks.view_localization.geometry import (
    compose,
    depth_scan,
    relative_pose,
    relative_pose_from_focus,
    scan_residuals,
    wrap,
)
from explore_plugins.tasks.view_localization.localizer import LocalizerSettings, ViewLocalizer
from explore_plugins.tasks.view_localization.pairs import PairSamplingConfig, enumerate_pairs, far_negatives

WALL_X = 4.0  # one wall, the plane x = 4: a view's centre depth is where its central ray meets it


def _views(poses: np.ndarray) -> ViewSet:
    cos = np.cos(poses[:, 2])
    centre = np.where(cos > 1e-6, (WALL_X - poses[:, 0]) / np.maximum(cos, 1e-6), 100.0)
    n = len(poses)
    return ViewSet(poses=poses, rgb=np.zeros((n, 2, 2, 3), np.uint8), centre_depth=centre,
                   depth=np.zeros((n, 2, 2), np.float32))  # fmt: skip


def _accepts(views: ViewSet, i: int, j: int, c: PairSamplingConfig) -> bool:
    lo, hi = c.depth_range
    x, y, h = views.poses[i]
    d_i = views.centre_depth[i]
    if i == j or not lo <= d_i <= hi:
        return False
    focus = np.array([x + d_i * math.cos(h), y + d_i * math.sin(h)])
    to_focus = focus - views.poses[j, :2]
    dist = float(np.linalg.norm(to_focus))
    aim = abs(float(wrap(math.atan2(to_focus[1], to_focus[0]) - views.poses[j, 2])))
    relative = abs(float(wrap(views.poses[j, 2] - h)))
    return (
        lo <= dist <= hi
        and aim <= math.radians(c.aim_tolerance_deg)
        and relative <= math.pi / 2
        and abs(views.centre_depth[j] - dist * math.cos(aim)) <= c.occlusion_m
    )


def test_enumerated_pairs_are_exactly_the_accepted_ones_with_their_labels():
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(0.0, 3.5, 300), rng.uniform(-2.0, 2.0, 300), rng.uniform(-1.6, 1.6, 300)])
    views, config = _views(poses), PairSamplingConfig()
    i, j, labels = enumerate_pairs(views, anchors=np.arange(len(poses)), config=config)
    expected = {(a, b) for a in range(len(poses)) for b in range(len(poses)) if _accepts(views, a, b, config)}
    assert len(expected) >= 50
    assert set(zip(i.tolist(), j.tolist())) == expected
    np.testing.assert_allclose(labels[:, 0], views.centre_depth[i])
    np.testing.assert_allclose(labels[:, 2], wrap(poses[j, 2] - poses[i, 2]))
    # only the chosen anchors are views i
    i_few, _, _ = enumerate_pairs(views, anchors=np.arange(20), config=config)
    assert set(i_few.tolist()) <= set(range(20))


def test_a_pair_on_a_ray_back_from_the_focus_gives_the_true_relative_pose():
    view_i = np.array([1.5, 0.0, 0.0])  # looks at the wall 2.5 m ahead: the focus is (4, 0)
    beta, d_j = math.radians(20.0), 2.0
    h_j = beta
    view_j = np.array([WALL_X - d_j * math.cos(h_j), -d_j * math.sin(h_j), h_j])
    views = _views(np.stack([view_i, view_j]))
    views.centre_depth[1] = d_j  # view j's central ray ends on the focus (a wall facing it there)
    i, j, labels = enumerate_pairs(views, anchors=np.array([0]), config=PairSamplingConfig())
    assert i.tolist() == [0] and j.tolist() == [1]
    np.testing.assert_allclose(labels[0], [2.5, d_j, beta])
    np.testing.assert_allclose(relative_pose_from_focus(*labels[0]), relative_pose(view_i, view_j), atol=1e-12)


def test_far_negatives_are_far():
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(0, 10, 80), rng.uniform(0, 10, 80), np.zeros(80)])
    neg_i, neg_j = far_negatives(poses, min_m=3.0, rng=rng)
    assert len(neg_i) >= 70
    assert (np.linalg.norm(poses[neg_i, :2] - poses[neg_j, :2], axis=1) >= 3.0).all()


def test_depth_scans_fit_best_at_the_true_relative_pose_and_the_check_finds_it():
    camera = CameraSpec(width=64, height=64)
    backend = SyntheticRoomBackend(camera=camera, motion=MotionSpec.avd_like())
    backend.load(scene_id="synthetic/room-000")
    memory = np.array([2.0, 2.5, 0.2])
    # the query looks at the memory view's point 2 m ahead from 2 m away, 20 deg to the left
    true = relative_pose_from_focus(2.0, 2.0, math.radians(20.0))
    query = compose(memory, true)
    depth = np.stack([np.asarray(backend.render(pose=Pose(*p)).depth, np.float32) for p in (memory, query)])
    scans = depth_scan(depth, hfov_deg=camera.hfov_deg, max_depth=camera.max_depth)
    assert np.isfinite(scans).all()
    # a flat wall straight ahead unprojects to constant forward distance: the scan's x is the depth row
    np.testing.assert_allclose(scans[0, :, 0], 0.5 * (depth[0, 31, ::2] + depth[0, 32, ::2]))
    hypotheses = np.stack([np.zeros(3), true, relative_pose_from_focus(2.0, 2.0, -math.radians(20.0))])[None]
    misfit = scan_residuals(scans[:1], scans[1:], hypotheses, cap_m=0.5)[0]
    assert misfit[1] < 0.7 * misfit[0] and misfit[1] < 0.7 * misfit[2], misfit
    # the localizer's check: P says the right distances but the wrong sign; the check flips it
    loc = ViewLocalizer.__new__(ViewLocalizer)
    loc.settings = LocalizerSettings(depth_check=True, hfov_deg=camera.hfov_deg, max_depth_m=camera.max_depth,
                                     check_cap_m=0.5)  # fmt: skip
    wrong = np.array([[2.0, 2.0, -math.radians(20.0)]])
    chosen = loc._checked(relative_pose_from_focus(*wrong.T), wrong, depth[:1], depth[1:])
    np.testing.assert_allclose(chosen[0], true, atol=1e-9)
