"""VAO on the bundled wrist-camera example: every kept point is one the camera at cam_pose can see."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from storage import materialise, read_episodes
from umigen.calibration import IngestOptions, calibrate_session
from umigen.generation import load_job
from umigen.geometry import invert, pose7_to_matrix, project_points
from umigen.io.session_folder import read_session


@pytest.fixture(scope="module")
def dataset(example_session, tmp_path_factory):
    ep = calibrate_session(read_session(example_session), options=IngestOptions(points=2048))
    uri = str(tmp_path_factory.mktemp("ds"))
    materialise(uri, [ep])
    return uri, ep


def generate(dataset, tmp_path, vao: bool):
    uri, ep = dataset
    spec = {
        "source": {"uri": uri, "format": "lance"},
        "state": {"position": [0, 3], "rotation6d": [3, 9]},
        "action": {"position": [0, 3], "rotation6d": [3, 9], "kind": "absolute"},
        "rest": "static",
        "annotation": {"auto": True},
        "placements": [{"object": [0.06, -0.04, 0.0, 0.5], "target": [-0.03, 0.05, 0.0, 0.0]}],
        "perturbations": {"count": 9},
        "points": 512,
        "vao": {
            "enabled": vao,
            "intrinsics": ep.meta.intrinsics.model_dump(),
            "camera": {"mount": "wrist", "T_ee_cam": ep.meta.T_ee_cam.matrix},
            "depth_range_m": [0.25, 1.0],
        },
    }
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    job = load_job(path, read_episodes=read_episodes)
    return job.generate(0), ep


def in_view(ep, intrinsics, depth_range, tolerance: float = 0.0) -> np.ndarray:
    """(T,) share of each frame's real points inside the image at cam_pose with depth in range, within
    ``tolerance`` (pixels and metres)."""
    out = []
    near, far = depth_range
    for t in range(ep.length):
        n = ep.point_count[t]
        T_cam_base = invert(pose7_to_matrix(ep.cam_pose[t]))
        cam = ep.point_cloud[t, :n, :3] @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
        uv, z = project_points(cam, intrinsics)
        inside = (uv[:, 0] > -tolerance) & (uv[:, 0] < intrinsics.width + tolerance)
        inside &= (uv[:, 1] > -tolerance) & (uv[:, 1] < intrinsics.height + tolerance)
        out.append((inside & (z > near - tolerance) & (z < far + tolerance)).mean())
    return np.array(out)


def test_every_kept_point_of_every_generated_frame_is_in_view(dataset, tmp_path):
    generated, source = generate(dataset, tmp_path, vao=True)
    assert len(generated) == 9
    for ep in generated:
        # stored float32 points re-projected through a float32 pose: the fingers sit right at the near
        # clip and points at the image's edge, which rounding may cross by a micrometre
        assert np.all(in_view(ep, source.meta.intrinsics, (0.25, 1.0), tolerance=1e-4) == 1.0)
        assert ep.meta.lineage.vao and ep.point_cloud_cam is not None


def test_without_vao_some_generated_points_lie_outside_the_view(dataset, tmp_path):
    generated, source = generate(dataset, tmp_path, vao=False)
    shares = np.stack([in_view(ep, source.meta.intrinsics, (0.25, 1.0)) for ep in generated])
    assert shares.min() < 1.0
