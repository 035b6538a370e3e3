"""DP3's own ``ReplayBuffer`` (../shared/reference/demogen, unmodified), run in the environment its
setup script makes (``.venv-demogen``): ``read ZARR`` loads ZARR as DP3's training code does and prints
what it sees as JSON."""

import json
import sys
from pathlib import Path

import numpy as np
import zarr

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference" / "demogen" / "diffusion_policies"
sys.path.insert(0, str(REFERENCE))

from diffusion_policies.common.replay_buffer import ReplayBuffer  # noqa: E402

if __name__ == "__main__":
    path = sys.argv[2]
    buffer = ReplayBuffer.copy_from_path(path, keys=["state", "action", "point_cloud"])
    first = buffer.get_episode(0)
    print(
        json.dumps(
            {
                "episodes": int(buffer.n_episodes),
                "steps": int(buffer.n_steps),
                "episode_ends": np.asarray(buffer.episode_ends[:]).tolist(),
                "shapes": {k: list(v.shape) for k, v in first.items()},
                "first_xyz_sum": float(np.asarray(first["point_cloud"][..., :3], dtype=np.float64).sum()),
                "attrs": zarr.open(path, mode="r").attrs.asdict(),
            }
        )
    )
