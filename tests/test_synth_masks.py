"""Contact is visible in the pixels: the instance masks show fingers meeting the target's
silhouette at contact, a gap during the reach, and a carried object moving with the hand."""

import cv2
import numpy as np
import pytest

from egoloc_jax.synth import clip_rng, generate_clip
from egoloc_jax.synth.plan import make_plan

SIZE = (424, 240)
KERNEL = np.ones((3, 3), np.uint8)


@pytest.fixture(scope="module")
def clip_gt_plan():
    clip, gt = generate_clip("desktil", 1, 1, size=SIZE)
    plan = make_plan("desktil", clip_rng(1, "desktil", 1), clutter="mid")
    return clip, gt, plan


def _touching(masks, t, value, grow=1):
    target = cv2.dilate((masks[t] == value).astype(np.uint8), KERNEL, iterations=grow) > 0
    return bool((target & (masks[t] == 1)).any())


def _target(gt):
    return next(o for o in gt.objects if o["role"] == "target")


def test_fingers_meet_the_target_silhouette_at_every_contact_frame(clip_gt_plan):
    clip, gt, _ = clip_gt_plan
    value = _target(gt)["mask_value"]
    c, s = clip.annotations.contact[0], clip.annotations.separation[0]
    for t in range(c, s):
        assert (gt.masks[t] == value).any(), t
        assert _touching(gt.masks, t, value), f"frame {t}: hand does not touch the target"


def test_a_gap_is_visible_during_the_reach(clip_gt_plan):
    clip, gt, _ = clip_gt_plan
    value = _target(gt)["mask_value"]
    c = clip.annotations.contact[0]
    far = [t for t in range(c) if np.linalg.norm(gt.wrist_global[t] - gt.wrist_global[c]) > 0.08]
    assert far, "the reach starts far from the object"
    for t in far:
        assert not _touching(gt.masks, t, value, grow=2), f"frame {t}: no gap during the reach"


def test_thumb_and_index_close_on_the_grasp_and_open_on_release(clip_gt_plan):
    clip, gt, _ = clip_gt_plan
    c, s = clip.annotations.contact[0], clip.annotations.separation[0]
    aperture = np.linalg.norm(gt.thumb_tip_cam - gt.index_tip_cam, axis=1)
    assert aperture[c - 2] > aperture[c] + 0.02
    assert np.allclose(aperture[c:s], aperture[c], atol=1e-6)  # a rigid grip while holding
    assert aperture[min(s + 1, len(aperture) - 1)] > aperture[s - 1] + 0.015


def test_the_carried_object_moves_with_the_hand(clip_gt_plan):
    clip, gt, plan = clip_gt_plan
    tgt = _target(gt)
    c, s = clip.annotations.contact[0], clip.annotations.separation[0]
    # World: rigid attachment over [contact, separation), at rest before and after.
    k = tgt["id"]
    rel = np.linalg.inv(plan.hand_pose[c]) @ plan.object_poses[k, c]
    for t in range(c, s):
        np.testing.assert_allclose(plan.hand_pose[t] @ rel, plan.object_poses[k, t], atol=1e-9)
    np.testing.assert_allclose(
        plan.object_poses[k, :c], np.broadcast_to(plan.object_poses[k, 0], (c, 4, 4))
    )
    after = plan.object_poses[k, s:]
    np.testing.assert_allclose(after, np.broadcast_to(after[0], after.shape))
    assert np.linalg.norm(after[0][:3, 3] - plan.object_poses[k, 0][:3, 3]) > 0.05

    # Pixels: the object's silhouette travels with the projected wrist.
    def centroid(t):
        ys, xs = np.nonzero(gt.masks[t] == tgt["mask_value"])
        return np.array([xs.mean(), ys.mean()])

    a, b = c + 1, s - 1
    d_obj = centroid(b) - centroid(a)
    d_wrist = np.subtract(clip.hands[b].wrist, clip.hands[a].wrist)
    assert np.linalg.norm(d_wrist) > 10
    assert np.linalg.norm(d_obj - d_wrist) < 0.35 * np.linalg.norm(d_wrist) + 3


def test_behind_path_distractors_overlap_the_hand_in_2d_without_touching():
    """The scale-aliasing case: z-buffered, the hand passes in front of an object in the image."""
    from egoloc_jax.synth.plan import _hand_sweep

    found = 0
    for index in (2, 5):
        plan = make_plan("desktil", clip_rng(2, "desktil", index), clutter="high")
        pts = _hand_sweep(plan)
        for o in (o for o in plan.objects if o.behind_path):
            found += 1
            top = o.size["h"] + o.size.get("neck", 0.0)
            # never touched in 3D: no hand point inside the object's volume
            d = np.linalg.norm(pts[:, :2] - o.pose[:2, 3], axis=1)
            assert not np.any((d < o.footprint) & (pts[:, 2] < top))
            # ...but some camera ray through the palm passes through it, behind the hand
            eye = plan.cam_to_world[:, :3, 3]
            palm = plan.hand_pose[:, :3, 3] + np.einsum(
                "tij,j->ti", plan.hand_pose[:, :3, :3], [0.0, 0.05, -0.02]
            )
            lam = np.linspace(1.0, 3.0, 200)
            ray = eye[:, None] + lam[None, :, None] * (palm - eye)[:, None]  # [T, L, 3]
            inside = (np.linalg.norm(ray[..., :2] - o.pose[:2, 3], axis=2) < o.footprint) & (
                (ray[..., 2] > 0) & (ray[..., 2] < top)
            )
            assert inside.any()
    assert found >= 2
