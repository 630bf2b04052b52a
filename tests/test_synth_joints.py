"""Manipulate in place: drawers slide only along their rail, doors swing only about the hinge."""

import numpy as np
import pytest

from egoloc_jax.synth import TASK_KINDS, clip_rng
from egoloc_jax.synth.plan import make_plan


def _plan(kind, index):
    return make_plan("manitil", clip_rng(3, "manitil", index), clutter="low", task_kind=kind)


@pytest.mark.parametrize("index", [0, 1])
def test_drawer_moves_only_along_its_rail_and_only_when_held(index):
    plan = _plan("drawer", index)
    drawer = next(o for o in plan.objects if o.kind == "drawer")
    poses = plan.object_poses[drawer.id]
    rail = np.asarray(drawer.extra["rail"])
    np.testing.assert_allclose(
        poses[:, :3, :3], np.broadcast_to(poses[0, :3, :3], (len(poses), 3, 3))
    )
    d = poses[:, :3, 3] - poses[0, :3, 3]
    off_rail = d - (d @ rail)[:, None] * rail
    assert np.abs(off_rail).max() < 1e-9
    travel = d @ rail
    assert travel.max() - travel.min() > 0.05
    moving = np.abs(np.diff(travel)) > 1e-9
    assert plan.in_contact[1:][moving].all()
    closed = np.asarray(drawer.extra["closed_pose"])[:3, 3]
    opening = (poses[:, :3, 3] - closed) @ rail
    assert opening.min() > -1e-9  # never pushed past closed into the cabinet
    assert opening.max() <= drawer.size["travel"] + 1e-9


@pytest.mark.parametrize("index", [0, 1])
def test_door_swings_only_about_its_hinge(index):
    plan = _plan("door", index)
    door = next(o for o in plan.objects if o.kind == "door")
    poses = plan.object_poses[door.id]
    # The door frame's origin is on the hinge axis: it never moves; rotation is about z only.
    np.testing.assert_allclose(
        poses[:, :3, 3], np.broadcast_to(poses[0, :3, 3], (len(poses), 3)), atol=1e-9
    )
    np.testing.assert_allclose(
        poses[:, 2, :3], np.broadcast_to([0, 0, 1], (len(poses), 3)), atol=1e-9
    )
    angle = np.unwrap(np.arctan2(poses[:, 1, 0], poses[:, 0, 0]))
    assert angle.max() - angle.min() > 0.6
    moving = np.abs(np.diff(angle)) > 1e-9
    assert plan.in_contact[1:][moving].all()


@pytest.mark.parametrize("kind", TASK_KINDS)
def test_manitil_clips_have_two_to_six_interactions_at_30_fps(kind):
    plan = _plan(kind, 2)
    assert plan.fps == 30.0 and 10 * 30 <= plan.num_frames <= 40 * 30
    assert 2 <= len(plan.interactions) <= 6
    assert plan.task_kind == kind
    last = -1
    for it in plan.interactions:
        assert last < it.contact < it.separation < plan.num_frames
        last = it.separation
