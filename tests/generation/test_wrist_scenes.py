"""Generation for a wrist camera (``rest: static``) is physically right: what the gripper sets down stays
on the moved target, the gripper's own points stay fixed in the camera frame, fused fill holds only
what the camera could see at that moment, the perturbation grid moves only the perturbed objects,
objects can be placed at absolute spots, and a skill may push an object instead of grasping it."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from schemas import InputError
from tests.generation.synthetic import (
    FINGERS_CAM,
    GRASP,
    LENGTH,
    RELEASE,
    T_EE_CAM,
    annotated,
    synthetic_episode,
    synthetic_spec,
)
from umigen.generation.fused import fused_scene
from umigen.generation.job import with_gripper
from umigen.generation.segments import ROBOT, segment_labels
from umigen.generation.sources import source_episode
from umigen.generation.synthesize import generate_variants
from umigen.generation.variants import box_centre, expand_variants, object_motion, object_offsets
from umigen.geometry import apply, invert, matrix_to_pose7, matrix_to_rot6d, pose7_to_matrix, translation
from umigen.segmentation.boxes import in_box

# rows of the toy cloud: table grid (12 × 12), target cube, manipulated cube, fingers
TABLE, TARGET, CUBE, FINGERS = slice(0, 144), slice(144, 294), slice(294, 444), slice(444, 484)
BIN_MOVE = [-0.02, 0.04, 0.0]
PLACEMENT = {"cube": [0.05, -0.03, 0.0], "bin": BIN_MOVE}


def generate(spec, episode=None):
    src, ann = annotated(spec, episode)
    return src, ann, generate_variants(src, ann, expand_variants(spec), spec)


def test_a_released_object_keeps_the_targets_motion_for_the_rest_of_the_episode():
    spec = synthetic_spec(points=600, placements=[PLACEMENT])
    src, _, (gen,) = generate(spec)
    X_bin = translation(BIN_MOVE)
    for t in range(RELEASE, LENGTH):
        expected = apply(X_bin, src.episode.point_cloud[t, CUBE, :3].astype(np.float64))
        np.testing.assert_allclose(gen.point_cloud[t, CUBE, :3], expected, atol=1e-5)
    # the set-down cube sits on the moved target, not where the source set it down
    last = gen.point_cloud[LENGTH - 1]
    assert np.linalg.norm(last[CUBE, :2].mean(0) - last[TARGET, :2].mean(0)) < 0.01


def test_grasp_and_release_are_judged_on_one_threshold_over_the_whole_signal():
    """A signal whose range inside the skill stage differs from the episode's (a simulated gripper:
    open at 0.079, holding the cube at 0.042, resting at 0.041 later) is not closed at a frame where the
    stage's own mid-range alone would say so, so the release found after the grasp never precedes it."""
    ep = synthetic_episode()
    width = np.where((np.arange(LENGTH) >= GRASP) & (np.arange(LENGTH) < RELEASE), 0.042, 0.079)
    width[GRASP] = 0.0602  # closed by the stage's range [0.042, 0.079], open by the episode's
    width[RELEASE + 2 :] = 0.041
    state = ep.agent_pos.copy()
    state[:, -1] = width
    ep = dataclasses.replace(ep, gripper=width.astype(np.float32), agent_pos=state)
    spec = synthetic_spec()
    stages = [dict(st) for st in spec.model_dump()["stages"]]
    stages[1].pop("grasp")
    _, ann = annotated(synthetic_spec(stages=stages), ep)
    skill = ann.stages[1]
    assert (skill.grasp_frame, skill.release_frame) == (GRASP + 1, RELEASE)


def test_the_grippers_points_stay_fixed_in_the_camera_frame_without_a_box_in_the_spec():
    spec = synthetic_spec(points=600, placements=[PLACEMENT])
    assert spec.gripper_box_cam is None
    _, ann, (gen,) = generate(spec)
    assert ann.gripper_box_cam is not None, "found in the source's views"
    T_cam_base = invert(pose7_to_matrix(gen.cam_pose))
    fingers_cam = apply(T_cam_base, gen.point_cloud[:, FINGERS, :3].astype(np.float64))
    np.testing.assert_allclose(fingers_cam, np.broadcast_to(FINGERS_CAM, fingers_cam.shape), atol=1e-5)


def test_the_found_gripper_box_holds_the_fingers_and_no_scene_point():
    src = source_episode(synthetic_episode(), synthetic_spec())
    _, ann = annotated(synthetic_spec())
    box = ann.gripper_box_cam
    assert np.all(in_box(FINGERS_CAM, box))
    assert not np.any(in_box(src.points_cam()[0, : CUBE.stop], box)), "table, target or cube at the start"


def test_the_gripper_box_wins_over_an_object_box():
    """Fingers reaching into the cube's box during the approach are the robot's, not the cube's."""
    spec = synthetic_spec()
    src, ann = annotated(spec)
    assert np.any(in_box(src.episode.point_cloud[:GRASP, FINGERS], ann.objects[0].box)), "premise"
    labels = segment_labels(ann, src, "static")
    assert np.all(labels[:, FINGERS] == ROBOT)


def test_fused_parts_hold_only_states_valid_when_offered_and_never_the_robot():
    spec = synthetic_spec(vao={"enabled": True, "camera": {"mount": "wrist"}, "occlusion": "zbuffer"})
    src, ann = annotated(spec)
    labels = segment_labels(ann, src, "static")
    scene = fused_scene(ann, src, labels, "static")
    set_down = apply(
        src.T_base_ee[RELEASE] @ invert(src.T_base_ee[GRASP]),
        src.episode.point_cloud[0, CUBE, :3].astype(np.float64),
    )
    fingers = src.episode.point_cloud[:, FINGERS, :3].reshape(-1, 3).astype(np.float64)
    for t in range(LENGTH):
        for part in scene.parts:
            if not part.start <= t < part.end:
                continue
            pts = part.points[:, :3]
            near_set_down = np.min(np.linalg.norm(pts[:, None] - set_down[None], axis=-1), axis=1) < 1e-3
            if t < RELEASE:
                assert not near_set_down.any(), f"the cube appears set down at frame {t}"
            assert np.min(np.linalg.norm(pts[:, None] - fingers[None], axis=-1)) > 1e-3, "a finger is fused"


def test_fused_fill_never_shows_the_set_down_cube_before_the_release():
    vao = {
        "enabled": True,
        "camera": {"mount": "wrist", "T_ee_cam": T_EE_CAM.tolist()},
        "depth_range_m": [0.05, 0.5],
        "occlusion": "zbuffer",
        "fill": "fused",
    }
    spec = synthetic_spec(vao=vao, points=2048, placements=[PLACEMENT])
    src, _, (gen,) = generate(spec)
    placed = apply(translation(BIN_MOVE), src.episode.point_cloud[RELEASE, CUBE, :3].mean(0))[0]
    top = src.episode.point_cloud[0, TARGET, 2].max()
    for t in range(22):  # until the end-effector descends towards the target with the cube
        pts = gen.point_cloud[t, : gen.point_count[t], :3]
        near = np.linalg.norm(pts[:, :2] - placed[:2], axis=1) < 0.02
        there = near & (pts[:, 2] > top + 0.002) & (pts[:, 2] < placed[2] + 0.03)
        assert not there.any(), f"the cube shows set down at frame {t}"


def test_the_perturbation_grid_moves_only_the_manipulated_object():
    spec = synthetic_spec(points=600, placements=[PLACEMENT], perturbations={"count": 9, "spacing_m": 0.015})
    src, ann, gen = generate(spec)
    offsets = [object_offsets(spec, v, ann) for v in expand_variants(spec)]
    assert len({o["bin"] for o in offsets}) == 1 and offsets[0]["bin"][:3] == tuple(BIN_MOVE)
    assert len({o["cube"] for o in offsets}) == 9
    for ep in gen:
        np.testing.assert_allclose(
            ep.point_cloud[0, TARGET, :3],
            apply(translation(BIN_MOVE), src.episode.point_cloud[0, TARGET, :3].astype(np.float64)),
            atol=1e-5,
        )


def test_an_object_a_placement_does_not_name_stays_exactly_where_it_is():
    spec = synthetic_spec(
        points=600, placements=[{"cube": [0.05, -0.03, 0.0]}], perturbations={"count": 9, "spacing_m": 0.015}
    )
    src, _, gen = generate(spec)
    for ep in gen:
        np.testing.assert_array_equal(ep.point_cloud[0, TARGET, :3], src.episode.point_cloud[0, TARGET, :3])


def test_named_perturbed_objects_replace_the_default():
    spec = synthetic_spec(
        placements=[PLACEMENT], perturbations={"count": 9, "spacing_m": 0.015, "objects": ["bin"]}
    )
    _, ann = annotated(spec)
    offsets = [object_offsets(spec, v, ann) for v in expand_variants(spec)]
    assert len({o["cube"] for o in offsets}) == 1 and len({o["bin"] for o in offsets}) == 9


def test_an_absolute_placement_puts_the_box_centre_there_in_every_source():
    spec = synthetic_spec(placements=[{"cube": {"at": [0.56, 0.04]}}])
    episodes = [synthetic_episode(), _shifted(synthetic_episode(), [0.03, -0.02, 0.0])]
    (v,) = expand_variants(spec)
    offsets = []
    for ep in episodes:
        _, ann = annotated(_boxes_follow(spec, ep), ep)
        offsets.append(object_offsets(spec, v, ann)["cube"])
        X = object_motion(offsets[-1], box_centre(ann.objects[0]))
        np.testing.assert_allclose(apply(X, box_centre(ann.objects[0]))[0, :2], [0.56, 0.04], atol=1e-6)
    np.testing.assert_allclose(np.subtract(offsets[0], offsets[1])[:2], [0.03, -0.02], atol=1e-6)


def test_an_absolute_yaw_needs_the_objects_source_yaw(tmp_path):
    spec = synthetic_spec(placements=[{"cube": {"at": [0.56, 0.04, 0.02, 0.5]}}])
    _, ann = annotated(spec)
    (v,) = expand_variants(spec)
    with pytest.raises(ValueError, match="needs its yaw in the source"):
        object_offsets(spec, v, ann)
    objects = [o | ({"yaw_rad": 0.2} if o["name"] == "cube" else {}) for o in spec.model_dump()["objects"]]
    yawed = synthetic_spec(placements=spec.placements, objects=objects)
    _, ann = annotated(yawed)
    assert object_offsets(yawed, v, ann)["cube"][3] == pytest.approx(0.3)


def test_a_push_skill_moves_the_object_and_the_end_effector_with_its_placement():
    ep = _push_episode()
    spec = synthetic_spec(
        points=ep.num_points,
        objects=[{"name": "cube", "role": "manipulated", "bbox": [[0.44, 0.07, 0.0], [0.6, 0.13, 0.05]]}],
        stages=[
            {"kind": "motion", "until": 8},
            {"kind": "skill", "object": "cube", "until": 20},
            {"kind": "motion"},
        ],
        placements=[{"cube": [0.03, 0.02, 0.0]}],
    )
    src, ann, (gen,) = generate(spec, ep)
    assert ann.stages[1].contact == "push" and ann.stages[1].grasp_frame is None
    X = translation([0.03, 0.02, 0.0])
    for t in range(ep.length):  # before, during and after the push: the cube follows its placement
        expected = apply(X, src.episode.point_cloud[t, CUBE, :3].astype(np.float64))
        np.testing.assert_allclose(gen.point_cloud[t, CUBE, :3], expected, atol=1e-5)
    for t in range(8, 20):  # the end-effector pushes it where it now is
        np.testing.assert_allclose(pose7_to_matrix(gen.ee_pose[t]), X @ src.T_base_ee[t], atol=1e-5)


def test_a_wrist_spec_with_no_way_to_find_the_gripper_is_refused():
    ep = synthetic_episode()
    ep = dataclasses.replace(
        ep, cam_pose=None, point_cloud_cam=None, meta=ep.meta.model_copy(update={"T_ee_cam": None})
    )
    spec = synthetic_spec(vao={"enabled": False, "camera": {"mount": "wrist"}})
    src = source_episode(ep, spec)
    _, ann = annotated(synthetic_spec())
    with pytest.raises(InputError, match=r"spec.yaml: gripper_box_cam: rest: static with a wrist camera"):
        with_gripper(spec, src, ann.model_copy(update={"gripper_box_cam": None}), "spec.yaml")


def test_a_wrist_camera_that_never_moves_cannot_show_its_gripper():
    ep = synthetic_episode()
    still = np.broadcast_to(ep.ee_pose[:1], ep.ee_pose.shape).copy()
    ep = dataclasses.replace(ep, ee_pose=still, point_cloud_cam=None, cam_pose=None)
    spec = synthetic_spec()
    with pytest.raises(
        InputError, match=r"gripper_box_cam: not given, and the gripper cannot be found .* travels"
    ):
        annotated(spec, ep)


def _shifted(ep, d):
    """The toy episode with its whole scene and trajectory moved by ``d`` (a source whose objects start
    elsewhere)."""
    T = translation(d)
    cloud = ep.point_cloud.copy()
    cloud[..., :3] = apply(T, cloud[..., :3].astype(np.float64)).astype(np.float32)
    state, action = ep.agent_pos.copy(), ep.action.copy()
    state[:, :3] += np.asarray(d, dtype=np.float32)
    action[:, :3] += np.asarray(d, dtype=np.float32)
    return dataclasses.replace(
        ep,
        point_cloud=cloud,
        ee_pose=matrix_to_pose7(T @ pose7_to_matrix(ep.ee_pose)).astype(np.float32),
        cam_pose=matrix_to_pose7(T @ pose7_to_matrix(ep.cam_pose)).astype(np.float32),
        agent_pos=state,
        action=action,
    )


def _boxes_follow(spec, ep):
    """``spec`` with its boxes moved as far as ``ep``'s scene is from the toy's."""
    d = ep.point_cloud[0, 0, :3] - synthetic_episode().point_cloud[0, 0, :3]
    objects = []
    for o in spec.model_dump()["objects"]:
        lo, hi = np.asarray(o["bbox"][0]) + d, np.asarray(o["bbox"][1]) + d
        objects.append(o | {"bbox": [lo.tolist(), hi.tolist()]})
    return synthetic_spec(placements=spec.placements, objects=objects)


def _push_episode():
    """The toy scene, but the end-effector comes down behind the cube, pushes it 6 cm along +x and rises
    again, gripper open throughout; the fingers in view as ever."""
    base = synthetic_episode()
    T = 28
    pose = pose7_to_matrix(base.ee_pose[0])
    keys = [
        (0, [0.45, 0.1, 0.15]),
        (8, [0.47, 0.1, 0.02]),
        (19, [0.53, 0.1, 0.02]),
        (T - 1, [0.6, 0.1, 0.15]),
    ]
    ee = np.broadcast_to(pose, (T, 4, 4)).copy()
    for (t0, a), (t1, b) in itertools.pairwise(keys):
        for t in range(t0, t1 + 1):
            ee[t, :3, 3] = np.asarray(a) + (np.asarray(b) - np.asarray(a)) * (t - t0) / (t1 - t0)
    T_base_cam = ee @ T_EE_CAM
    cloud = np.repeat(base.point_cloud[:1], T, axis=0).copy()
    cloud[:, CUBE, 0] += (np.clip((np.arange(T) - 8) / 11, 0, 1) * 0.06)[:, None].astype(np.float32)
    cloud[:, FINGERS, :3] = apply(T_base_cam, np.broadcast_to(FINGERS_CAM, (T, *FINGERS_CAM.shape)))
    gripper = np.full(T, 0.08, dtype=np.float32)
    state = np.concatenate([ee[:, :3, 3], matrix_to_rot6d(ee[:, :3, :3]), gripper[:, None]], axis=1)
    return dataclasses.replace(
        base,
        point_cloud=cloud,
        point_count=np.full(T, FINGERS.stop, dtype=np.int32),
        point_cloud_cam=None,
        cam_pose=matrix_to_pose7(T_base_cam).astype(np.float32),
        ee_pose=matrix_to_pose7(ee).astype(np.float32),
        agent_pos=state.astype(np.float32),
        action=np.concatenate([state[1:], state[-1:]]).astype(np.float32),
        gripper=gripper,
    )
