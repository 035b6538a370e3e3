"""Checkpoints as safetensors + JSON only (never pickles), in LeRobot's layout::

    <out_dir>/checkpoints/
      last                              # text: the name of the newest complete checkpoint
      000500/
        pretrained_model/               # what inference loads (``load_policy``)
          config.json                   # {"format": "umigen-policy/1", "policy": a registered policy config}
          model.safetensors             # EMA weights + normaliser buffers (normalizer.fields.*)
          train_config.json             # the TrainConfig of the run
        training_state/                 # what ``resume`` needs besides the above
          model.safetensors             # the optimised (non-EMA) weights
          optimizer_state.safetensors   # AdamW moments, keys state.<param index>.<name>
          training_step.json            # {"step", "ema_step", "optimizer_param_groups", "wall_s"}

A checkpoint is written to ``<step>.tmp`` and renamed when complete, then ``last`` is replaced.
``wall_s`` is the wall time training took to reach the checkpoint, summed over resumed runs (work
redone after an interruption, since the checkpoint before it, not counted).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import torch
from pydantic import ValidationError
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from schemas import InputError
from schemas.policy import PolicyFile, TrainConfig
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.common.ema import EMA
from umigen.policy.constants import (
    CHECKPOINT_FORMAT,
    CHECKPOINTS_DIR,
    CONFIG_FILE,
    LAST_FILE,
    MODEL_FILE,
    OPTIMIZER_STATE_FILE,
    PICKLE_SUFFIXES,
    PRETRAINED_DIR,
    RAW_MODEL_FILE,
    TRAIN_CONFIG_FILE,
    TRAINING_STATE_DIR,
    TRAINING_STEP_FILE,
)
from umigen.policy.factory import make_policy

_META = {"format": CHECKPOINT_FORMAT}


def _save_tensors(tensors: dict[str, torch.Tensor], path: Path) -> None:
    save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(path), metadata=_META)


def _load_tensors(path: Path) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file; a corrupt file or a NaN or infinite weight is an InputError
    (found here, at load, not at the first rollout step)."""
    if not path.is_file():
        raise InputError(path, "file", "missing")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise InputError(path, "file", f"not a readable safetensors file ({err})") from None
    for key, value in tensors.items():
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise InputError(path, key, "holds NaN or infinite values")
    return tensors


def load_weights(module: nn.Module, path: Path) -> None:
    """Load a safetensors file into ``module``; any missing, unexpected or mis-shaped key is an error."""
    tensors = _load_tensors(path)
    own = module.state_dict()
    missing, unexpected = sorted(set(own) - set(tensors)), sorted(set(tensors) - set(own))
    if missing or unexpected:
        raise InputError(path, "keys", f"missing {missing[:5]}, unexpected {unexpected[:5]}")
    for key, value in tensors.items():
        if value.shape != own[key].shape:
            raise InputError(
                path, key, f"shape {tuple(value.shape)}, the config builds {tuple(own[key].shape)}"
            )
    module.load_state_dict(tensors)  # copies into the module's own device and dtype


def save_pretrained(directory: Path, policy: Diffusion3DPolicy) -> None:
    """``config.json`` + ``model.safetensors`` of ``policy`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / CONFIG_FILE).write_text(PolicyFile(policy=policy.config).model_dump_json(indent=2))
    _save_tensors(policy.state_dict(), directory / MODEL_FILE)


def _refuse_pickles(directory: Path) -> None:
    pickles = sorted(p.name for p in directory.iterdir() if p.suffix in PICKLE_SUFFIXES)
    if pickles and not (directory / MODEL_FILE).is_file():
        raise InputError(
            directory / pickles[0],
            "weights",
            "refusing to load a pickle: checkpoints are read only from safetensors + JSON",
        )


def resolve_checkpoint(path: str | Path) -> Path:
    """The ``pretrained_model`` directory meant by a run dir, a checkpoint dir or the directory itself."""
    path = Path(path)
    if path.is_file():
        what = "refusing to load a pickle" if path.suffix in PICKLE_SUFFIXES else "not a checkpoint directory"
        raise InputError(path, "checkpoint", what + ": pass the checkpoint directory (safetensors + JSON)")
    path = last_checkpoint(path) or path
    if (path / PRETRAINED_DIR).is_dir():
        path = path / PRETRAINED_DIR
    if not path.is_dir():
        raise InputError(path, "checkpoint", "no such directory")
    _refuse_pickles(path)
    if not (path / CONFIG_FILE).is_file():
        raise InputError(path / CONFIG_FILE, "checkpoint", "missing: not a policy checkpoint directory")
    return path


def read_policy_file(path: Path) -> PolicyFile:
    try:
        return PolicyFile.model_validate_json(path.read_text())
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None


def load_policy(path: str | Path, num_inference_steps: int | None = None) -> Diffusion3DPolicy:
    """The policy (EMA weights, in eval mode) of a checkpoint; see ``resolve_checkpoint`` for ``path``.

    ``num_inference_steps`` replaces the config's number of DDIM steps (an inference-time choice).
    """
    directory = resolve_checkpoint(path)
    config = read_policy_file(directory / CONFIG_FILE).policy
    if num_inference_steps is not None:
        config = type(config).model_validate(
            {**config.model_dump(), "num_inference_steps": num_inference_steps}
        )
    policy = make_policy(config)
    load_weights(policy, directory / MODEL_FILE)
    return policy.eval()


def save_checkpoint(
    out_dir: Path,
    step: int,
    policy: Diffusion3DPolicy,
    ema: EMA[Diffusion3DPolicy],
    optimizer: torch.optim.Optimizer,
    train_config: TrainConfig,
    wall_s: float,
) -> Path:
    """Write the checkpoint after ``step`` optimisation steps, ``wall_s`` seconds of training; returns
    its directory."""
    root = out_dir / CHECKPOINTS_DIR
    final, tmp = root / f"{step:06d}", root / f"{step:06d}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    save_pretrained(tmp / PRETRAINED_DIR, ema.model)
    (tmp / PRETRAINED_DIR / TRAIN_CONFIG_FILE).write_text(train_config.model_dump_json(indent=2))
    state_dir = tmp / TRAINING_STATE_DIR
    state_dir.mkdir()
    _save_tensors(policy.state_dict(), state_dir / RAW_MODEL_FILE)
    opt = optimizer.state_dict()
    _save_tensors(
        {f"state.{i}.{name}": t for i, s in opt["state"].items() for name, t in s.items()},
        state_dir / OPTIMIZER_STATE_FILE,
    )
    info = {
        "step": step,
        "ema_step": ema.step,
        "optimizer_param_groups": opt["param_groups"],
        "wall_s": wall_s,
    }
    (state_dir / TRAINING_STEP_FILE).write_text(json.dumps(info, indent=2))
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    pointer = root / f"{LAST_FILE}.tmp"
    pointer.write_text(final.name)
    os.replace(pointer, root / LAST_FILE)
    return final


def export_pretrained(checkpoint: str | Path, out: Path) -> Path:
    """Copy what inference loads of a checkpoint (``resolve_checkpoint``: a run's ``--out``, a
    checkpoint folder or its ``pretrained_model``) to ``out``: ``config.json``, ``model.safetensors``
    (EMA weights and normaliser) and ``train_config.json``, without the training state (optimizer
    moments and raw weights, about two thirds of a checkpoint). ``load_policy(out)`` loads it; ``out``
    is written whole (a temporary folder renamed), replacing an earlier export, never anything else."""
    source = resolve_checkpoint(checkpoint)
    load_weights(make_policy(read_policy_file(source / CONFIG_FILE).policy), source / MODEL_FILE)  # it loads
    out = Path(out)
    if out.exists() and not (out / CONFIG_FILE).is_file():
        raise InputError(out, "--out", "exists and is not an exported policy: refusing to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    for name in (CONFIG_FILE, MODEL_FILE, TRAIN_CONFIG_FILE):
        if (source / name).is_file():
            shutil.copy2(source / name, tmp / name)
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)
    return out


def last_checkpoint(out_dir: Path) -> Path | None:
    """The checkpoint ``checkpoints/last`` names: a folder of ``checkpoints`` itself (a name that
    leads anywhere else, by ``..``, an absolute path or a link, is an InputError)."""
    root = out_dir / CHECKPOINTS_DIR
    last = root / LAST_FILE
    if not last.is_file():
        return None
    name = last.read_text().strip()
    target = root / name
    if Path(name).name != name or name in ("", ".", "..") or target.resolve().parent != root.resolve():
        raise InputError(last, "checkpoint", f"names {name!r}, not a checkpoint folder of {root}")
    return target


def load_training_state(
    checkpoint: Path, policy: Diffusion3DPolicy, ema: EMA[Diffusion3DPolicy], optimizer: torch.optim.Optimizer
) -> int:
    """Restore weights, EMA and optimizer from ``checkpoint``; returns the step it was saved after."""
    state_dir = checkpoint / TRAINING_STATE_DIR
    _refuse_pickles(state_dir)
    load_weights(policy, state_dir / RAW_MODEL_FILE)
    load_weights(ema.model, checkpoint / PRETRAINED_DIR / MODEL_FILE)
    info = json.loads((state_dir / TRAINING_STEP_FILE).read_text())
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in _load_tensors(state_dir / OPTIMIZER_STATE_FILE).items():
        _, index, name = key.split(".", 2)
        state.setdefault(int(index), {})[name] = value
    optimizer.load_state_dict({"state": state, "param_groups": info["optimizer_param_groups"]})
    ema.step = int(info["ema_step"])
    return int(info["step"])


def training_wall_s(checkpoint: Path) -> float:
    """Seconds of training that reached ``checkpoint`` (0 for a checkpoint written before they were kept)."""
    info = json.loads((checkpoint / TRAINING_STATE_DIR / TRAINING_STEP_FILE).read_text())
    return float(info.get("wall_s", 0.0))
