"""Fixtures of the policy tests: one torch thread, a toy Lance dataset, one short training run."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.policy.support import tiny_train
from tests.policy.toy import write_toy_dataset
from umigen.policy import train


@pytest.fixture(autouse=True)
def _threads() -> None:
    torch.set_num_threads(1)  # tiny models: threads only add synchronisation, worst on a shared machine


@pytest.fixture(scope="session")
def toy_uri(tmp_path_factory: pytest.TempPathFactory) -> str:
    return write_toy_dataset(tmp_path_factory.mktemp("toy") / "dataset")


@pytest.fixture(scope="session")
def trained(toy_uri: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The final checkpoint directory of a 40-step tiny DP3 run on the toy dataset."""
    return train(tiny_train(toy_uri, tmp_path_factory.mktemp("run")))
