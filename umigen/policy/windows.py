"""Sequence windows over episodes and the seeded batch sampler (pure numpy).

Frames are addressed by their position in the episode-sorted frame order: episode ``e`` occupies
positions ``starts[e] .. starts[e] + lengths[e] - 1``. A window is ``horizon`` positions; like
diffusion_policy's ``SequenceSampler`` it may start up to ``pad_before`` frames before an episode and
end up to ``pad_after`` frames after it, the missing frames repeating the first / last one.
"""

from __future__ import annotations

import numpy as np


def sequence_windows(
    starts: np.ndarray, lengths: np.ndarray, horizon: int, pad_before: int, pad_after: int
) -> np.ndarray:
    """(W, horizon) int64 frame positions of every window of every episode, episode by episode."""
    out = []
    offsets = np.arange(horizon)
    for start, length in zip(starts.tolist(), lengths.tolist(), strict=True):
        first = np.arange(-pad_before, length - horizon + pad_after + 1)
        if len(first):
            out.append(start + np.clip(first[:, None] + offsets[None, :], 0, length - 1))
    return np.concatenate(out).astype(np.int64) if out else np.zeros((0, horizon), np.int64)


class BatchSampler:
    """Which windows form the batch of optimisation step ``step``: epoch ``step // steps_per_epoch``
    visits a seeded permutation of all windows in consecutive slices (the last partial one dropped).

    A pure function of ``(seed, step)``, so resuming at step k draws exactly the batches an
    uninterrupted run would.
    """

    def __init__(self, num_windows: int, batch_size: int, seed: int) -> None:
        if num_windows < 1:
            raise ValueError("no training windows: every episode is shorter than the window")
        self.num_windows = num_windows
        self.batch_size = min(batch_size, num_windows)
        self.seed = seed
        self.steps_per_epoch = num_windows // self.batch_size

    def indices(self, step: int) -> np.ndarray:
        epoch, k = divmod(step, self.steps_per_epoch)
        perm = np.random.default_rng([self.seed, epoch]).permutation(self.num_windows)
        return perm[k * self.batch_size : (k + 1) * self.batch_size]
