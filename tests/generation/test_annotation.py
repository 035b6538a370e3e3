"""Annotation: automatic stages and objects on the example, saved as an editable artefact."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

from schemas import InputError
from schemas.annotation import Annotation, AnnotationSet, Box, ObjectLabel, Stage
from tests.generation.synthetic import GRASP, OBJECT_CENTRE, TARGET_CENTRE, synthetic_episode, synthetic_spec
from umigen.calibration import IngestOptions, calibrate_session
from umigen.example import GroundTruth
from umigen.generation.job import annotate_sources, read_annotations, write_annotations
from umigen.generation.sources import source_episode
from umigen.io.session_folder import read_session
from umigen.segmentation.auto import auto_annotation, detect_stages, gripper_events


@pytest.fixture(scope="module")
def episode(example_session):
    return calibrate_session(read_session(example_session), options=IngestOptions(points=4096))


def test_automatic_stages_follow_the_gripper_events(episode, example_session):
    gt = GroundTruth.load(example_session)
    ann = auto_annotation(episode)
    kinds = [(s.kind, s.object) for s in ann.stages]
    assert kinds == [("motion", None), ("skill", "object"), ("motion", None), ("skill", "target")]
    grasp, place = ann.stages[1], ann.stages[3]
    assert (
        grasp.start <= gt.event_frame("close_start") <= grasp.grasp_frame <= gt.event_frame("close_end") + 1
    )
    assert place.start <= gt.event_frame("open_start")
    ends = np.array([s.end for s in ann.stages])
    assert np.all(np.abs(ends - gt.stage_until) <= 8), (ends, gt.stage_until)


def test_automatic_boxes_hold_the_true_objects(episode, example_session):
    gt = GroundTruth.load(example_session)
    ann = auto_annotation(episode)
    for label, aabb in ((ann.object("object"), gt.object_aabb), (ann.object("target"), gt.target_aabb)):
        centre = aabb.mean(axis=0)
        assert np.all(np.asarray(label.box.min)[:2] < centre[:2]) and np.all(
            centre[:2] < np.asarray(label.box.max)[:2]
        )
        assert label.box.min[2] > 0.0, "the table stays out of the box"


def test_annotations_round_trip_through_the_saved_file(episode, tmp_path):
    ann = auto_annotation(episode)
    path = write_annotations(tmp_path / "annotations.json", [ann])
    assert read_annotations(path) == AnnotationSet(annotations=[ann])


def test_an_edited_annotation_with_a_gap_is_refused(episode, tmp_path):
    path = write_annotations(tmp_path / "annotations.json", [auto_annotation(episode)])
    text = path.read_text().replace('"start": 0', '"start": 1', 1)
    path.write_text(text)
    with pytest.raises(InputError, match=r"annotations.json: annotations.0: stage 0 must start at frame 0"):
        read_annotations(path)


def test_a_skill_stage_moves_with_its_object_and_a_motion_stage_with_none():
    assert Stage(kind="skill", start=0, end=5, object="cube").skill_object == "cube"
    with pytest.raises(ValueError, match=r"stage \[5, 9\) is a motion stage: it moves with no object"):
        _ = Stage(kind="motion", start=5, end=9).skill_object


def test_a_gripper_that_never_closes_cannot_be_annotated():
    with pytest.raises(ValueError, match="never changes"):
        gripper_events(np.full(10, 0.08))


CUBE = ObjectLabel(name="cube", role="manipulated", box=Box(min=(0.45, -0.05, 0.0), max=(0.55, 0.05, 0.05)))
BIN = ObjectLabel(name="bin", role="target", box=Box(min=(0.45, 0.45, 0.0), max=(0.55, 0.55, 0.05)))


def _path(*waypoints: tuple[float, float, float], frames: int = 10) -> np.ndarray:
    """(T, 3): straight segments between waypoints, ``frames`` per segment."""
    legs = [np.linspace(a, b, frames, endpoint=False) for a, b in itertools.pairwise(waypoints)]
    return np.concatenate([*legs, [waypoints[-1]]])


def test_a_grasp_closed_outside_the_radius_still_makes_a_skill_holding_it():
    ee = _path((0.5, -0.4, 0.3), (0.5, -0.2, 0.2), (0.5, 0.0, 0.4))  # never within 6 cm of the cube
    stages = detect_stages(ee, [CUBE], close=10, open_=None, threshold_m=0.06)
    skill = next(s for s in stages if s.kind == "skill")
    assert skill.start <= 10 < skill.end
    Annotation(episode_id="x", length=len(ee), stages=stages, objects=[CUBE])  # a valid annotation


def test_no_target_skill_when_the_episode_ends_before_reaching_the_target():
    ee = _path((0.5, -0.3, 0.3), (0.5, 0.0, 0.03), (0.5, 0.2, 0.3))  # grasps, then leaves; no bin
    stages = detect_stages(ee, [CUBE, BIN], close=10, open_=len(ee) - 1, threshold_m=0.06)
    assert [s.kind for s in stages] == ["motion", "skill", "motion"] and stages[-1].end == len(ee)


def unseen_cube(frames: int, cube_points: int = 150):
    """The toy episode with its cube out of the wrist camera's view in frames ``[0, frames)``: there,
    the cube's points (after the table's and the target's) are left out."""
    ep = synthetic_episode(cube_points=cube_points)
    first = 12 * 12 + cube_points  # the table grid, then the target
    cloud, count = ep.point_cloud.copy(), ep.point_count.copy()
    for t in range(frames):
        kept = np.delete(cloud[t, : count[t]], np.s_[first : first + cube_points], axis=0)
        cloud[t] = 0.0
        cloud[t, : len(kept)] = kept
        count[t] = len(kept)
    return dataclasses.replace(ep, point_cloud=cloud, point_count=count, point_cloud_cam=None)


def inside(box: Box, p: np.ndarray) -> bool:
    return bool(np.all(np.asarray(box.min) < p) and np.all(p < np.asarray(box.max)))


def test_an_object_out_of_view_at_the_first_frame_is_found_in_the_frames_before_the_grasp():
    ann = auto_annotation(unseen_cube(frames=2))
    obj, target = ann.object("object"), ann.object("target")
    assert inside(obj.box, OBJECT_CENTRE) and not inside(obj.box, TARGET_CENTRE)
    assert inside(target.box, TARGET_CENTRE)
    skill = next(s for s in ann.stages if s.kind == "skill")
    assert skill.object == "object" and skill.grasp_frame == GRASP and skill.end - skill.start > 1


def test_no_object_near_the_grasp_is_refused_with_its_distance():
    ep = unseen_cube(frames=GRASP)  # only the bin is ever seen before the grasp
    spec = synthetic_spec(annotation={"auto": True}, objects=[], stages=[])
    with pytest.raises(InputError) as err:
        annotate_sources(spec, [source_episode(ep, spec)], Path("spec.yaml"))
    assert str(err.value).startswith(
        "spec.yaml: annotation.auto: episode toy: no object within 0.06 m of the end-effector when the "
        f"gripper closes (frame {GRASP}): the nearest one seen in the frames before the grasp (0-9) is 0.2"
    )
