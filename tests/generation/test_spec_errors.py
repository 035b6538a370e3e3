"""Bad generation input fails with one line naming the file and the field; nothing is generated."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from pydantic import ValidationError

from schemas import InputError
from schemas.generation import GenerationSpec
from storage import read_episodes
from tasks.specs import write_spec
from tests.flows.support import toy_sources
from tests.generation.synthetic import synthetic_episode, synthetic_spec
from umigen.generation import load_job
from umigen.generation.annotate import annotation_from_spec
from umigen.generation.job import read_spec
from umigen.generation.sources import source_episode


def annotate(spec: GenerationSpec):
    return annotation_from_spec(spec, 0, 1, source_episode(synthetic_episode(), spec), "spec.yaml")


STAGES = [
    {"kind": "motion", "until": 4},
    {"kind": "skill", "object": "cube", "until": 16},
    {"kind": "motion", "until": 22},
    {"kind": "skill", "object": "bin"},
]


def test_stages_that_overlap_are_refused():
    stages = [dict(s) for s in STAGES]
    stages[2]["until"] = 12
    with pytest.raises(InputError, match=r"spec.yaml: stages.2.until: 12 does not follow"):
        annotate(synthetic_spec(stages=stages))


def test_stages_that_exceed_the_episode_are_refused():
    stages = [dict(s) for s in STAGES]
    stages[3]["until"] = 99
    with pytest.raises(InputError, match=r"stages.3.until: 99 exceeds episode toy's 34 frames"):
        annotate(synthetic_spec(stages=stages))


def test_stages_that_stop_short_of_the_end_leave_a_gap():
    stages = [dict(s) for s in STAGES]
    stages[3]["until"] = 25
    with pytest.raises(InputError, match=r"stages: end at frame 25, but episode toy has 34 frames"):
        annotate(synthetic_spec(stages=stages))


def test_a_box_that_holds_no_point_is_refused():
    objects = [
        {"name": "cube", "role": "manipulated", "bbox": [[2.0, 2.0, 2.0], [2.1, 2.1, 2.1]]},
        {"name": "bin", "role": "target", "bbox": [[0.46, -0.19, 0.0], [0.54, -0.11, 0.07]]},
    ]
    with pytest.raises(
        InputError, match=r"objects.0.bbox: holds no point of episode toy's frames before the gr"
    ):
        annotate(synthetic_spec(objects=objects))


def _hidden_at_first(episode, box):
    """``episode`` with the points in ``box`` moved out of view at frame 0 (the wrist camera comes
    upon the object only during the approach)."""
    lo, hi = np.asarray(box)
    inside = np.all((episode.point_cloud[0, :, :3] >= lo) & (episode.point_cloud[0, :, :3] <= hi), axis=1)
    episode.point_cloud[0, inside, :3] = -10.0
    return episode


def test_with_rest_static_the_object_need_only_be_seen_before_its_grasp():
    spec = synthetic_spec()
    episode = _hidden_at_first(synthetic_episode(), spec.objects[0].bbox)
    ann = annotation_from_spec(spec, 0, 1, source_episode(episode, spec), "spec.yaml")
    assert ann.object("cube").box.min == tuple(spec.objects[0].bbox[0])


def test_with_rest_robot_the_object_must_be_seen_in_the_first_frame():
    spec = synthetic_spec(rest="robot")
    episode = _hidden_at_first(synthetic_episode(), spec.objects[0].bbox)
    with pytest.raises(InputError, match=r"objects.0.bbox: holds no point of episode toy's first frame"):
        annotation_from_spec(spec, 0, 1, source_episode(episode, spec), "spec.yaml")


def test_a_placement_naming_an_unknown_object_is_refused(tmp_path):
    spec = synthetic_spec().model_dump(mode="json")
    spec["placements"] = [{"mug": [0.1, 0.0, 0.0]}]
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(InputError) as err:
        read_spec(path)
    assert str(err.value) == f"{path}: placements.0: unknown object 'mug' (known: ['cube', 'bin'])"


def test_a_vao_camera_without_intrinsics_is_refused(tmp_path):
    from tests.generation.synthetic import T_EE_CAM
    from umigen.generation.job import GenerationJob, _check_generable
    from umigen.generation.variants import expand_variants

    ep = synthetic_episode()
    ep.meta = ep.meta.model_copy(update={"intrinsics": None})
    spec = synthetic_spec(vao={"enabled": True, "camera": {"mount": "wrist", "T_ee_cam": T_EE_CAM.tolist()}})
    src = source_episode(ep, spec)
    job = GenerationJob(spec, tmp_path / "s.yaml", "h", [src], [annotate(spec)], expand_variants(spec))
    with pytest.raises(InputError, match=r"s.yaml: vao.intrinsics: required"):
        _check_generable(job)


def test_vao_without_a_camera_is_refused():
    with pytest.raises(ValidationError, match=r"vao.camera: required"):
        synthetic_spec(vao={"enabled": True})


def test_a_yawed_placement_of_a_position_only_source_is_refused(tmp_path):
    from umigen.generation.job import GenerationJob, _check_generable
    from umigen.generation.variants import expand_variants

    spec = synthetic_spec(state={"position": [0, 3]})
    ep = synthetic_episode()
    ep.ee_pose = None
    job = GenerationJob(
        spec, tmp_path / "s.yaml", "h", [source_episode(ep, spec)], [annotate(spec)], expand_variants(spec)
    )
    with pytest.raises(InputError, match="needs source end-effector orientations"):
        _check_generable(job)


def test_an_invalid_yaml_spec_names_its_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("source: {uri: x}\nobjects: []\nstages: [{kind: motion}]\nplacements: [{}]\n")
    with pytest.raises(InputError, match=r"bad.yaml: objects: List should have at least 1 item"):
        read_spec(path)


@pytest.mark.parametrize(
    ("stages", "message"),
    [
        (
            [{"kind": "motion", "until": 4}, {"kind": "motion", "until": 8}, *STAGES[1:]],
            "stages 0 and 1 are both motion",
        ),
        (
            [STAGES[0], {"kind": "skill", "object": "cube", "until": 22}, STAGES[3]],
            "stages 1 and 2: a skill on 'bin' follows one on 'cube' with no motion stage",
        ),
    ],
)
def test_stages_that_cannot_be_replanned_are_refused(stages, message):
    with pytest.raises(InputError, match=f"spec.yaml: stages: {message}"):
        annotate(synthetic_spec(stages=stages))


def test_an_inverted_box_is_one_line_naming_the_box():
    spec = synthetic_spec()
    data = spec.model_dump(mode="json")
    data["objects"][0]["bbox"] = [[0.53, 0.13, 0.05], [0.47, 0.07, 0.0]]
    with pytest.raises(InputError) as err:
        annotate(GenerationSpec.model_validate(data))
    assert str(err.value).startswith("spec.yaml: objects.0.bbox: ") and "\n" not in str(err.value)
    assert "errors.pydantic.dev" not in str(err.value)


@pytest.mark.parametrize(
    ("field", "dims", "message"),
    [
        (
            "state",
            {"position": [0, 3], "rotation6d": [3, 9]},
            r"state.rotation6d: dims \[3, 9\] exceed episode toy's 7",
        ),
        (
            "action",
            {"position": [8, 11], "kind": "absolute"},
            r"action.position: dims \[8, 11\] exceed episode toy's 10",
        ),
    ],
)
def test_dims_beyond_the_episode_vectors_are_refused_naming_the_field(field, dims, message):
    ep = synthetic_episode()
    if field == "state":
        ep = dataclasses.replace(ep, agent_pos=ep.agent_pos[:, :7])
    with pytest.raises(InputError, match=f"spec.yaml: {message}"):
        source_episode(ep, synthetic_spec(**{field: dims}), "spec.yaml")


def test_a_missing_source_episode_is_named_whole(tmp_path):
    toy_sources(str(tmp_path / "src"))
    spec = synthetic_spec(
        source={"uri": str(tmp_path / "src"), "format": "lance", "episodes": ["toy-0", "nope"]}
    )
    with pytest.raises(InputError, match=r"s.yaml: source.episodes: .*no episode 'nope'$"):
        load_job(write_spec(spec, tmp_path / "s.yaml"), read_episodes=read_episodes)
