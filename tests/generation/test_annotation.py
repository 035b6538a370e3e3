"""Annotation: automatic stages and objects on the example, saved as an editable artefact."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import InputError
from schemas.annotation import AnnotationSet
from umigen.calibration import IngestOptions, calibrate_session
from umigen.example import GroundTruth
from umigen.generation.job import read_annotations, write_annotations
from umigen.io.session_folder import read_session
from umigen.segmentation.auto import auto_annotation, gripper_events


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


def test_a_gripper_that_never_closes_cannot_be_annotated():
    with pytest.raises(ValueError, match="never changes"):
        gripper_events(np.full(10, 0.08))
