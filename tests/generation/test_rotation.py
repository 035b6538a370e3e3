"""Yawed placements rotate a skill stage about its object's vertical axis, grasp included."""

from __future__ import annotations

import numpy as np

from tests.generation.synthetic import GRASP, OBJECT_CENTRE, annotated, synthetic_spec
from umigen.generation.synthesize import generate_variants
from umigen.generation.variants import expand_variants, object_motion, object_offsets
from umigen.geometry import invert, matrix_to_rot6d, pose7_to_matrix


def generate(spec):
    src, ann = annotated(spec)
    return src, ann, generate_variants(src, ann, expand_variants(spec), spec)[0]


def test_the_grasp_pose_keeps_its_pose_relative_to_the_object():
    spec = synthetic_spec()
    src, ann, gen = generate(spec)
    X = object_motion(object_offsets(spec, expand_variants(spec)[0], ann)["cube"], OBJECT_CENTRE)
    T_obj_src = np.eye(4)
    T_obj_src[:3, 3] = OBJECT_CENTRE
    T_obj_gen = X @ T_obj_src
    ee_src = pose7_to_matrix(src.episode.ee_pose[GRASP])
    ee_gen = pose7_to_matrix(gen.ee_pose[GRASP])
    np.testing.assert_allclose(invert(T_obj_gen) @ ee_gen, invert(T_obj_src) @ ee_src, atol=1e-6)


def test_skill_end_effector_poses_rotate_by_the_placement_yaw():
    spec = synthetic_spec()
    src, ann, gen = generate(spec)
    skill = ann.stages[1]
    src_R = pose7_to_matrix(src.episode.ee_pose[skill.start : skill.end])[:, :3, :3]
    gen_R = pose7_to_matrix(gen.ee_pose[skill.start : skill.end])[:, :3, :3]
    rel = gen_R @ np.swapaxes(src_R, 1, 2)
    yaw = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])
    np.testing.assert_allclose(yaw, 0.6, atol=1e-6)
    np.testing.assert_allclose(rel[:, 2, 2], 1.0, atol=1e-9)


def test_object_points_rotate_about_the_objects_vertical_axis():
    spec = synthetic_spec(points=600)
    src, _ann, gen = generate(spec)
    first = src.episode.point_cloud[0, :, :3]
    in_cube = np.all((first > [0.47, 0.07, 0.0]) & (first < [0.53, 0.13, 0.05]), axis=1)
    moved = gen.point_cloud[0, in_cube, :3]
    X = object_motion((0.05, -0.03, 0.0, 0.6), OBJECT_CENTRE)
    np.testing.assert_allclose(moved, first[in_cube] @ X[:3, :3].T + X[:3, 3], atol=1e-6)
    centre_src = first[in_cube].mean(axis=0)
    centre_gen = moved.mean(axis=0)
    np.testing.assert_allclose(centre_gen[:2] - centre_src[:2], [0.05, -0.03], atol=2e-3)
    np.testing.assert_allclose(centre_gen[2], centre_src[2], atol=1e-9)


def test_static_scene_stays_put_and_the_carried_object_moves_with_the_gripper():
    spec = synthetic_spec(points=600)
    src, _ann, gen = generate(spec)
    t = 18
    table = np.abs(src.episode.point_cloud[t, :, 2]) < 1e-9
    np.testing.assert_array_equal(gen.point_cloud[t, table, :3], src.episode.point_cloud[t, table, :3])
    ee_src, ee_gen = pose7_to_matrix(src.episode.ee_pose[t]), pose7_to_matrix(gen.ee_pose[t])
    carried = (src.episode.point_cloud[t, :, 2] > 0.06) & ~table
    rel_src = src.episode.point_cloud[t, carried, :3] @ invert(ee_src)[:3, :3].T + invert(ee_src)[:3, 3]
    rel_gen = gen.point_cloud[t, carried, :3] @ invert(ee_gen)[:3, :3].T + invert(ee_gen)[:3, 3]
    np.testing.assert_allclose(rel_gen, rel_src, atol=1e-5)


def test_motion_stages_join_the_skill_stages_without_jumps():
    spec = synthetic_spec()
    _, _, gen = generate(spec)
    steps = np.linalg.norm(np.diff(gen.ee_pose[:, :3], axis=0), axis=1)
    assert steps.max() < 0.06


def test_state_and_action_orientations_follow_the_generated_end_effector():
    spec = synthetic_spec()
    _, _, gen = generate(spec)
    R = pose7_to_matrix(gen.ee_pose)[:, :3, :3]
    np.testing.assert_allclose(gen.agent_pos[:, 3:9], matrix_to_rot6d(R), atol=1e-5)
    np.testing.assert_allclose(gen.agent_pos[:, :3], gen.ee_pose[:, :3], atol=1e-5)
    np.testing.assert_allclose(gen.action[:-1, :9], gen.agent_pos[1:, :9], atol=1e-5)


def test_the_grasp_frame_comes_from_the_gripper_when_the_spec_omits_it():
    stages = [dict(s) for s in synthetic_spec().model_dump()["stages"]]
    stages[1]["grasp"] = None
    _, ann, _ = generate(synthetic_spec(stages=stages))
    assert ann.stages[1].grasp_frame == GRASP
