"""docs/extending.md's toy policy (tests/policy/toy_policy.py): registered from its one file, the
command line's checks accept it, it trains through the real loop, and its checkpoint loads back while
it is registered, and only then."""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest
import torch

from schemas import InputError
from schemas.policy import POLICIES, DiffusionPolicyConfig, PolicyPreset, policy_names, register_policy
from tasks.policy import train_config
from umigen.policy import load_policy, make_config, train
from umigen.policy.constants import CONFIG_FILE, PRETRAINED_DIR

TOY = "tests.policy.toy_policy"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def toy() -> Iterator[ModuleType]:
    """The toy policy's module, imported (so registered) for one test; the registry forgets it after."""
    module = importlib.import_module(TOY)
    yield module
    POLICIES.pop("toy", None)
    sys.modules.pop(TOY)


def test_a_policy_registered_from_one_file_trains_and_loads_back(
    toy: ModuleType, toy_uri: str, tmp_path: Path
) -> None:
    assert policy_names() == ("dp3", "idp3", "toy")
    config = train_config(
        toy_uri, tmp_path, "toy", steps=2, batch_size=4, checkpoint_every=2, log_every=1, progress=False
    )
    assert isinstance(config.policy, toy.ToyConfig) and config.policy.shape_meta.num_points == 32
    checkpoint = train(config)
    saved = json.loads((checkpoint / PRETRAINED_DIR / CONFIG_FILE).read_text())
    assert saved["policy"]["type"] == "toy" and saved["policy"]["down_dims"] == [16, 32]
    policy = load_policy(checkpoint)
    assert isinstance(policy, toy.ToyPolicy) and isinstance(policy.config, toy.ToyConfig)
    obs = {"point_cloud": torch.rand(1, 2, 32, 3), "agent_pos": torch.rand(1, 2, 10)}
    with torch.no_grad():
        assert policy.predict_action(obs).shape == (1, 4, 10)  # the cpu preset's n_action_steps


def test_a_checkpoint_of_an_unregistered_policy_is_refused_naming_the_field(
    toy: ModuleType, toy_uri: str, tmp_path: Path
) -> None:
    checkpoint = train(train_config(toy_uri, tmp_path, "toy", steps=1, batch_size=4, progress=False))
    del POLICIES["toy"]
    with pytest.raises(InputError, match=r"config\.json: policy: Input tag 'toy' .* 'dp3', 'idp3'"):
        load_policy(checkpoint)
    with pytest.raises(ValueError, match=r"unknown policy 'toy'; known: \['dp3', 'idp3'\]"):
        make_config("toy")


def test_a_registration_must_name_the_configs_type_and_every_preset() -> None:
    cpu_only = {"cpu": PolicyPreset(num_points=8)}
    with pytest.raises(ValueError, match=r"Nameless\.type must default to 'nameless'"):
        register_policy("nameless")(type("Nameless", (DiffusionPolicyConfig,), {"presets": cpu_only}))
    dp3 = POLICIES["dp3"].config
    with pytest.raises(ValueError, match=r"presets must be published, cpu"):
        register_policy("dp3")(type("CpuOnly", (dp3,), {"presets": cpu_only}))
    with pytest.raises(ValueError, match=r"policy 'dp3' is already registered by DP3Config"):
        register_policy("dp3")(type("Another", (dp3,), {}))
    assert policy_names() == ("dp3", "idp3")


def test_the_guide_shows_the_toy_policy_as_it_is_and_counts_its_lines() -> None:
    guide = (ROOT / "docs" / "extending.md").read_text()
    source = (ROOT / "tests" / "policy" / "toy_policy.py").read_text()
    lines = source.splitlines()
    assert source in guide
    assert f"{len(lines)} lines, {sum(1 for line in lines if line.strip())} of them not blank" in guide
