"""The policy factory: a registered policy's config, model and processor, by name.

The registry is ``schemas.policy.POLICIES``: a config class registered by name (``register_policy``).
The factory builds from it, importing on first use the policy's implementation module, which holds the
model ``<X>Policy`` of config class ``<X>Config`` (LeRobot's naming) and ``make_processor(config)``
(raw cloud → policy input). DP3 and iDP3 live in ``umigen/policy/dp3/`` and ``umigen/policy/idp3/``
(``modeling_*``, ``processor_*``). Importing this module does not import torch.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, Any

from schemas.policy import DiffusionPolicyConfig, Preset, registered_policy

if TYPE_CHECKING:
    from umigen.policy.common.diffusion import Diffusion3DPolicy
    from umigen.policy.common.points import CloudProcessor


def _implementation(name: str) -> ModuleType:
    return importlib.import_module(registered_policy(name).implementation)


def make_config(name: str, preset: Preset = "cpu", **kwargs: Any) -> DiffusionPolicyConfig:
    """A typed config of policy ``name`` from one of its presets (``published`` or ``cpu``); see
    ``DiffusionPolicyConfig.from_preset`` for ``kwargs``."""
    return registered_policy(name).config.from_preset(preset, **kwargs)


def policy_class(name: str) -> Callable[[DiffusionPolicyConfig], Diffusion3DPolicy]:
    """The model class ``<X>Policy`` of policy ``name`` (config class ``<X>Config``), built from a config."""
    model = registered_policy(name).config.__name__.removesuffix("Config") + "Policy"
    return getattr(_implementation(name), model)


def make_policy(config: DiffusionPolicyConfig) -> Diffusion3DPolicy:
    """A freshly initialised policy (identity normaliser) for ``config``."""
    return policy_class(config.type)(config)


def make_processor(config: DiffusionPolicyConfig) -> CloudProcessor:
    """The raw-frame (M, 6) → policy-input (N, C) preprocessing of ``config``'s policy."""
    return _implementation(config.type).make_processor(config)
