"""Ground-truth consistency of synthetic clips: poses, wrist projection, contact flags, files."""

import json

import numpy as np
import pytest

from egoloc_jax.synth import generate_clip, read_ground_truth, write_synthetic_clip

SIZE = (160, 96)


@pytest.fixture(scope="module")
def desk():
    return generate_clip("desktil", 3, 7, size=SIZE)


def _project(k, p):
    return np.array([k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy])


def test_poses_are_rigid_and_start_at_identity(desk):
    clip, gt = desk
    assert gt.poses.shape == (clip.meta.num_frames, 4, 4)
    assert gt.poses.dtype == np.float64
    np.testing.assert_allclose(gt.poses[0], np.eye(4), atol=1e-12)
    rot = gt.poses[:, :3, :3]
    np.testing.assert_allclose(
        rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-9)
    np.testing.assert_allclose(gt.poses[:, 3], np.broadcast_to([0, 0, 0, 1], (len(rot), 4)))


def test_wrist_global_through_inverse_pose_projects_to_hands_json(desk):
    clip, gt = desk
    k = clip.meta.intrinsics
    checked = 0
    for t, hand in enumerate(clip.hands):
        cam = np.linalg.inv(gt.poses[t]) @ np.append(gt.wrist_global[t], 1.0)
        np.testing.assert_allclose(cam[:3], gt.wrist_cam[t], atol=1e-9)
        if hand.wrist is None:
            continue
        np.testing.assert_allclose(_project(k, cam[:3]), hand.wrist, atol=1e-6)
        checked += 1
    assert checked >= clip.meta.num_frames // 2


def test_hand_noise_is_pixel_noise_of_the_stated_size():
    clip0, _ = generate_clip("desktil", 3, 7, size=SIZE)
    clip1, _ = generate_clip("desktil", 3, 7, size=SIZE, hand_noise_px=2.0)
    d = [
        np.subtract(a.wrist, b.wrist)
        for a, b in zip(clip0.hands, clip1.hands, strict=True)
        if a.wrist is not None and b.wrist is not None
    ]
    d = np.array(d)
    assert 1.0 < d.std() < 3.5
    np.testing.assert_array_equal(clip0.rgb, clip1.rgb)  # noise only touches hands.json


def test_in_contact_agrees_with_annotations(desk):
    clip, gt = desk
    ann = clip.annotations
    assert len(ann.contact) == len(ann.separation) == 1
    expect = np.zeros(clip.meta.num_frames, bool)
    for c, s in zip(ann.contact, ann.separation, strict=True):
        assert 0 < c < s < clip.meta.num_frames
        expect[c:s] = True
    np.testing.assert_array_equal(gt.in_contact, expect)
    assert ((gt.touched_object >= 0) == gt.in_contact).all()
    target = [o for o in gt.objects if o["role"] == "target"]
    assert {int(x) for x in gt.touched_object[gt.in_contact]} == {target[0]["id"]}


def test_hands_json_fields_and_visibility(desk):
    clip, _ = desk
    w, h = clip.meta.width, clip.meta.height
    for t, hand in enumerate(clip.hands):
        assert hand.t == t
        if hand.bbox is None:
            assert hand.score == 0.0 or hand.wrist is not None
            continue
        x0, y0, x1, y1 = hand.bbox
        assert 0 <= x0 < x1 <= w - 1 and 0 <= y0 < y1 <= h - 1
        assert hand.score == 1.0
        for p in (hand.wrist, hand.thumb_tip, hand.index_tip):
            if p is not None:
                assert 0 <= p[0] <= w - 1 and 0 <= p[1] <= h - 1


def test_written_gt_folder_round_trips(desk, tmp_path):
    clip, gt = desk
    folder = write_synthetic_clip(clip, gt, tmp_path / clip.name)
    back = read_ground_truth(folder)
    np.testing.assert_array_equal(back.poses, gt.poses)
    np.testing.assert_array_equal(back.wrist_global, gt.wrist_global)
    np.testing.assert_array_equal(back.in_contact, gt.in_contact)
    np.testing.assert_array_equal(back.touched_object, gt.touched_object)
    np.testing.assert_array_equal(back.masks, gt.masks)
    np.testing.assert_array_equal(back.object_poses, gt.object_poses)
    assert back.object_poses.shape == (len(gt.objects), clip.meta.num_frames, 4, 4)
    assert back.masks.dtype == np.uint8
    assert back.info["preset"] == "desktil" and back.info["clutter"] == "low"
    assert back.info["seed"] == 7 and back.info["index"] == 3
    ann = json.loads((folder / "annotations.json").read_text())
    assert ann == {
        "contact": list(clip.annotations.contact),
        "separation": list(clip.annotations.separation),
    }
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["depth_unit_m"] == 0.001 and meta["fps"] == 5.0
    assert meta["num_frames"] == 30


def test_intrinsics_scale_a_d435i():
    from egoloc_jax.synth import d435i_intrinsics

    k = d435i_intrinsics(424, 240)
    assert k.fx == pytest.approx(302.1, abs=0.2) and k.cx == pytest.approx(211.5)
    k = d435i_intrinsics(640, 480)
    assert k.fx == pytest.approx(615.0) and k.cy == pytest.approx(239.5)


def test_clutter_mixed_cycles_levels():
    from egoloc_jax.synth import resolve_clutter

    assert [resolve_clutter("mixed", i) for i in range(4)] == ["low", "mid", "high", "low"]
    assert resolve_clutter("high", 0) == "high"
    with pytest.raises(ValueError, match="clutter"):
        resolve_clutter("extreme", 0)


def test_head_motion_is_smooth_and_under_about_15_degrees_per_second():
    from egoloc_jax.synth import clip_rng
    from egoloc_jax.synth.plan import make_plan

    for preset, index in (("desktil", 0), ("desktil", 4), ("manitil", 1)):
        plan = make_plan(preset, clip_rng(2, preset, index), clutter="low")
        r = plan.cam_to_world[:, :3, :3]
        rel = np.einsum("tji,tjk->tik", r[:-1], r[1:])
        angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        rate = angle * plan.fps
        assert rate.max() < 18.0, (preset, index, rate.max())  # 15 deg/s plus jitter
        assert rate.mean() > 0.2  # the head does move
        step = np.linalg.norm(np.diff(plan.cam_to_world[:, :3, 3], axis=0), axis=1) * plan.fps
        assert step.max() < 0.25  # metres per second: a seated head sways


def test_vga_size_renders_with_vga_intrinsics():
    clip, gt = generate_clip("desktil", 2, 1, size=(640, 480))
    assert clip.rgb.shape == (30, 480, 640, 3) and gt.masks.shape == (30, 480, 640)
    assert clip.meta.intrinsics.fx == pytest.approx(615.0)


def test_motion_blur_smooths_moving_frames():
    size = (212, 120)
    blurred, gt = generate_clip("desktil", 2, 1, size=size, motion_blur=True)
    sharp, _ = generate_clip("desktil", 2, 1, size=size)
    assert gt.info["motion_blur"] is True
    c = blurred.annotations.contact[0]

    def energy(img):
        return float(np.abs(np.diff(img.astype(np.float32), axis=1)).mean())

    assert energy(blurred.rgb[c - 3]) < energy(sharp.rgb[c - 3])
    np.testing.assert_array_equal(blurred.depth, sharp.depth)  # depth is a global shutter
