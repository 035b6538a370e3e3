"""Cloud preprocessing (frames, counts, crops, depth clip, voxels, sampling) and the normaliser."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from schemas.policy import EMAConfig
from tests.policy.support import tiny_dp3, tiny_idp3
from umigen.policy.common.ema import EMA
from umigen.policy.common.normalizer import Normalizer
from umigen.policy.common.points import fit_points, random_rows
from umigen.policy.factory import make_processor


def _cloud(m: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xyz = rng.uniform([-0.5, -0.5, 0.2], [0.5, 0.5, 1.5], size=(m, 3))
    return np.hstack([xyz, np.full((m, 3), 255.0)]).astype(np.float32)


def test_fit_points_samples_down_and_repeats_up() -> None:
    pts = _cloud(100)[:, :3]
    down = fit_points(pts, 32)
    assert down.shape == (32, 3)
    assert {tuple(p) for p in down} <= {tuple(p) for p in pts}
    assert len({tuple(p) for p in down}) == 32  # distinct farthest points
    up = fit_points(pts[:5], 12)
    assert up.shape == (12, 3) and {tuple(p) for p in up} == {tuple(p) for p in pts[:5]}
    assert np.array_equal(fit_points(pts[:0], 4), np.zeros((4, 3), np.float32))


def test_dp3_processor_ignores_padding_rows_and_keeps_xyz() -> None:
    proc = make_processor(tiny_dp3())
    cloud = _cloud(64)
    cloud[40:] = 0.0  # padding after point_count = 40
    out = proc(cloud, 40)
    assert out.shape == (32, 3) and out.dtype == np.float32
    assert not np.any(np.all(out == 0.0, axis=1))  # no padding point survives
    assert {tuple(p) for p in out} <= {tuple(p) for p in cloud[:40, :3]}


def test_dp3_crop_and_color_channels() -> None:
    proc = make_processor(tiny_dp3(color=True, crop=((-0.1, -0.1, 0.0), (0.1, 0.1, 2.0))))
    cloud = _cloud(400)
    out = proc(cloud)
    assert out.shape == (32, 6)
    assert np.all(np.abs(out[:, :2]) <= 0.1 + 1e-6)
    np.testing.assert_allclose(out[:, 3:], 1.0)  # rgb 0–255 scaled to [0, 1]


def test_idp3_processor_clips_camera_depth_then_voxelises_then_draws_at_random() -> None:
    config = tiny_idp3(depth_range_m=(0.3, 1.0), voxel_m=0.05)
    proc = make_processor(config)
    cloud = _cloud(2000)
    out = proc(cloud, rng=np.random.default_rng(0))
    assert out.shape == (32, 3)
    assert np.all((out[:, 2] >= 0.3) & (out[:, 2] <= 1.0))
    # every kept point is alone in its 5 cm voxel
    keys = np.floor(out / 0.05).astype(int)
    assert len({tuple(k) for k in keys}) == len(out)
    # the 32 are drawn from the voxel survivors by the generator: the same seed, the same draw
    np.testing.assert_array_equal(proc(cloud, rng=np.random.default_rng(0)), out)
    assert not np.array_equal(proc(cloud, rng=np.random.default_rng(1)), out)
    kept = {tuple(p) for p in proc.prepare(cloud)}
    assert len(kept) > 32 and {tuple(p) for p in out} <= kept
    with pytest.raises(ValueError, match="generator"):
        proc(cloud)


def test_random_rows_draw_real_rows_without_replacement_and_cycle_when_short() -> None:
    rng = np.random.default_rng(0)
    rows = random_rows(np.array([10, 3, 0]), 12, 6, rng)
    assert rows.shape == (3, 6)
    assert len(set(rows[0].tolist())) == 6 and rows[0].max() < 10  # 6 distinct of the 10 real rows
    assert set(rows[1].tolist()) == {0, 1, 2} and np.array_equal(rows[1, :3], rows[1, 3:])
    proc = make_processor(tiny_idp3())
    prepared = np.ones((2, 40, 3), np.float32)
    drawn = proc.draw(prepared, np.array([40, 0]), rng)
    assert drawn.shape == (2, 32, 3) and np.all(drawn[0] == 1) and np.all(drawn[1] == 0)


def test_idp3_needs_a_camera_frame_for_depth_clipping() -> None:
    with pytest.raises(ValueError, match="frame: cam"):
        tiny_idp3(frame="base", depth_range_m=(0.1, 1.0))
    assert tiny_idp3(frame="base").depth_range_m is None


def test_processor_frames_batch_matches_single_frames() -> None:
    proc = make_processor(tiny_dp3())
    clouds = np.stack([_cloud(64, s) for s in range(3)])
    counts = np.array([64, 50, 20])
    batch = proc.frames(clouds, counts)
    for i in range(3):
        np.testing.assert_array_equal(batch[i], proc(clouds[i], int(counts[i])))
    idp3 = make_processor(tiny_idp3(depth_range_m=(0.3, 1.0)))
    prepared, kept = idp3.prepare_frames(clouds, counts)
    for i in range(3):
        np.testing.assert_array_equal(prepared[i, : kept[i]], idp3.prepare(clouds[i], int(counts[i])))
        assert np.all(prepared[i, kept[i] :] == 0)
    with pytest.raises(ValueError, match="draws anew"):
        idp3.frames(clouds, counts)


def test_ema_moves_towards_the_source_by_the_scheduled_decay() -> None:
    source = torch.nn.Linear(3, 2)
    ema = EMA(source, EMAConfig(power=0.75))
    start = ema.model.weight.clone()
    with torch.no_grad():
        source.weight.add_(1.0)
    ema.update()  # step 0: decay 0, a copy
    torch.testing.assert_close(ema.model.weight, source.weight)
    decay = ema.decay()
    assert ema.step == 1 and decay == pytest.approx(1 - 2**-0.75)
    with torch.no_grad():
        source.weight.add_(1.0)
    ema.update()
    torch.testing.assert_close(ema.model.weight, decay * (start + 1) + (1 - decay) * source.weight)
    source.load_state_dict({k: torch.zeros_like(v) for k, v in source.state_dict().items()})
    before, decay = ema.model.weight.clone(), ema.decay()
    ema.update()  # a reloaded source is still followed (loading keeps its tensors)
    torch.testing.assert_close(ema.model.weight, decay * before)


def test_normaliser_round_trip_and_range() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(size=(500, 10)).astype(np.float32) * np.arange(1, 11) + 3.0
    data[:, 4] = 0.25  # a constant dimension
    norm = Normalizer({"action": 10})
    norm.fit({"action": (data.min(0), data.max(0))})
    x = torch.from_numpy(data)
    n = norm.normalize("action", x)
    assert n.min() >= -1 - 1e-5 and n.max() <= 1 + 1e-5
    np.testing.assert_allclose(n.min(0).values[[0, 1, 9]], -1.0, atol=1e-5)
    np.testing.assert_allclose(n.max(0).values[[0, 1, 9]], 1.0, atol=1e-5)
    np.testing.assert_allclose(n[:, 4], 0.0, atol=1e-6)  # constant dims map to the middle
    torch.testing.assert_close(norm.unnormalize("action", n), x, rtol=1e-5, atol=1e-5)


def test_normaliser_acts_on_xyz_only_and_is_saved_in_the_state_dict() -> None:
    norm = Normalizer({"point_cloud": 3})
    norm.fit({"point_cloud": (np.zeros(3), np.full(3, 2.0))})
    pts = torch.tensor([[[2.0, 0.0, 1.0, 0.5, 0.5, 0.5]]])
    out = norm.normalize("point_cloud", pts)
    torch.testing.assert_close(out, torch.tensor([[[1.0, -1.0, 0.0, 0.5, 0.5, 0.5]]]))
    torch.testing.assert_close(norm.unnormalize("point_cloud", out), pts)
    assert set(norm.state_dict()) == {"fields.point_cloud.scale", "fields.point_cloud.offset"}
    with pytest.raises(ValueError, match="missing"):
        norm.fit({})
