"""LeRobot's own dataset code, run in LeRobot's environment (``.venv-lerobot``, made by
scripts/setup.sh), not ours: ``read ROOT`` loads ROOT with ``LeRobotDataset`` and prints what it sees as
JSON; ``write ROOT`` makes a small point-cloud dataset with ``LeRobotDataset.create``.

torchvision's binary operators do not load beside our CPU build of torch (its wheel links CUDA
libraries), and ``import torchvision`` fails registering a fake kernel for the missing ``nms``/``qnms``
operators. LeRobot's dataset code uses torchvision only for image transforms and video decoding, which
point-cloud datasets never reach; declaring the two operators' schemas lets the real torchvision (and
LeRobot) import.
"""

import json
import sys

import numpy as np
import torch

_lib = torch.library.Library("torchvision", "DEF")
_lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
_lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402


def read(root: str) -> dict:
    ds = LeRobotDataset("local/umigen", root=root)
    items = [ds[i] for i in (0, len(ds) - 1)]
    return {
        "frames": len(ds),
        "episodes": ds.num_episodes,
        "fps": ds.fps,
        "features": sorted(ds.features),
        "tasks": [items[0]["task"], items[-1]["task"]],
        "shapes": {k: list(v.shape) for k, v in items[0].items() if isinstance(v, torch.Tensor)},
        "first_cloud": items[0]["observation.point_cloud"].numpy().tolist(),
        "last_state": items[-1]["observation.state"].numpy().tolist(),
        "last_episode": int(items[-1]["episode_index"]),
        "stats_keys": sorted(ds.meta.stats),
    }


def write(root: str) -> dict:
    features = {
        "observation.state": {"dtype": "float32", "shape": (10,), "names": None},
        "observation.point_cloud": {"dtype": "float32", "shape": (64, 6), "names": None},
        "action": {"dtype": "float32", "shape": (10,), "names": None},
    }
    ds = LeRobotDataset.create("local/lerobot-made", fps=15, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for length in (4, 6):
        for t in range(length):
            ds.add_frame(
                {
                    "observation.state": np.full(10, t, np.float32),
                    "observation.point_cloud": rng.random((64, 6), dtype=np.float32),
                    "action": np.full(10, t + 1, np.float32),
                    "task": f"push {length}",
                }
            )
        ds.save_episode()
    ds.finalize()
    return {"frames": len(ds), "episodes": ds.num_episodes}


if __name__ == "__main__":
    verb, root = sys.argv[1:3]
    print(json.dumps({"read": read, "write": write}[verb](root)))
