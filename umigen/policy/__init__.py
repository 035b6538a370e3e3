"""3D diffusion policies (DP3, iDP3, any registered one): training from Lance datasets, seeded sim
evaluation.

Public API (torch, diffusers and Lance are imported on first use, not by ``import umigen.policy``):

- ``make_config(name, preset="cpu", **kw)``: the typed config of a registered policy (``schemas.policy``)
- ``train(TrainConfig) -> Path``: the final checkpoint directory
- ``load_policy(path)``: a policy from a checkpoint (safetensors + JSON only)
- ``export_pretrained(checkpoint, out)``: what inference loads, without the training state
- ``evaluate(checkpoint, task, robots, trials, seed) -> EvalReport``
- ``reexec_with_malloc_tuning()``: restart a CPU training command with glibc tuned for it

Layout: ``dp3/`` and ``idp3/`` each hold ``modeling_*`` and ``processor_*``, built by ``factory`` from
the config class registered in ``schemas.policy`` (docs/extending.md adds one); ``common/`` the shared
UNet, normaliser, EMA and preprocessing; ``constants`` the names.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what __getattr__ gives, for type checkers (importing these here would load torch)
    from umigen.policy.checkpoint import export_pretrained, load_policy
    from umigen.policy.evaluation import evaluate
    from umigen.policy.factory import make_config, make_policy
    from umigen.policy.runtime import reexec_with_malloc_tuning
    from umigen.policy.training import train

_EXPORTS = {
    "make_config": "umigen.policy.factory",
    "make_policy": "umigen.policy.factory",
    "train": "umigen.policy.training",
    "load_policy": "umigen.policy.checkpoint",
    "export_pretrained": "umigen.policy.checkpoint",
    "evaluate": "umigen.policy.evaluation",
    "reexec_with_malloc_tuning": "umigen.policy.runtime",
}

__all__ = [  # _EXPORTS' names
    "evaluate",
    "export_pretrained",
    "load_policy",
    "make_config",
    "make_policy",
    "reexec_with_malloc_tuning",
    "train",
]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'umigen.policy' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
