"""The policy registry: name → configuration, modeling and processor modules, imported only when used.

Each policy ``<name>`` lives in ``umigen/policy/<name>/`` as ``configuration_<name>.make_config``
(presets), ``modeling_<name>`` (the ``nn.Module``) and ``processor_<name>.make_processor`` (raw cloud →
policy input), LeRobot's layout. Importing this module does not import torch.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import TYPE_CHECKING, Any

from schemas.policy import DP3Config, IDP3Config

if TYPE_CHECKING:
    from umigen.policy.common.diffusion import Diffusion3DPolicy
    from umigen.policy.common.points import CloudProcessor

POLICIES: dict[str, str] = {"dp3": "DP3Policy", "idp3": "IDP3Policy"}


def _module(name: str, part: str) -> ModuleType:
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; known: {sorted(POLICIES)}")
    return importlib.import_module(f"umigen.policy.{name}.{part}_{name}")


def make_config(name: str, preset: str = "cpu", **kwargs: Any) -> DP3Config | IDP3Config:
    """A typed config of policy ``name`` from one of its presets (``published`` or ``cpu``)."""
    return _module(name, "configuration").make_config(preset, **kwargs)


def policy_class(name: str) -> type[Diffusion3DPolicy]:
    return getattr(_module(name, "modeling"), POLICIES[name])


def make_policy(config: DP3Config | IDP3Config) -> Diffusion3DPolicy:
    """A freshly initialised policy (identity normaliser) for ``config``."""
    return policy_class(config.type)(config)


def make_processor(config: DP3Config | IDP3Config) -> CloudProcessor:
    """The raw-frame (M, 6) → policy-input (N, C) preprocessing of ``config``'s policy."""
    return _module(config.type, "processor").make_processor(config)
