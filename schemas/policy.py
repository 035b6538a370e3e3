"""Typed configuration of the 3D diffusion policies (DP3, iDP3), their training, and evaluation reports.

A policy's config is what its checkpoint's ``config.json`` holds; with the weights it rebuilds the policy
exactly. Policies are registered by name (``register_policy``, ``POLICIES``): a ``PolicyConfig`` field
takes the config of any registered one, chosen by its ``type`` (docs/extending.md). ``ShapeMeta`` is
the diffusion_policy-style contract between dataset, policy and environment:

- ``obs.point_cloud``: ``(N, C)`` per frame, C = 3 (xyz) or 6 (xyz + rgb scaled to [0, 1])
- ``obs.agent_pos``:   ``(S,)`` proprioception, e.g. (10,) = ee xyz + rot6d + gripper opening
- ``action``:          ``(A,)``, e.g. (10,) = target ee xyz + rot6d (base frame) + gripper command

Frames: ``PointCloudConfig.frame`` is ``base`` (robot base, z up) or ``cam`` (camera optical frame,
OpenCV), as in DESIGN.md §3; actions and ``agent_pos`` are always in the base frame.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, TypeVar, get_args

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    SerializeAsAny,
    TypeAdapter,
    model_validator,
)

from schemas.placement import Placement

Camera = Literal["wrist", "front"]
Frame = Literal["base", "cam"]
Preset = Literal["published", "cpu"]  # every policy's presets: the paper's sizes, and CPU-trainable
Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class ObsShape(_Strict):
    """One observation key's per-frame shape and kind."""

    shape: tuple[int, ...]
    type: Literal["point_cloud", "low_dim"]


class ActionShape(_Strict):
    shape: tuple[int]


class ShapeMeta(_Strict):
    """Per-frame shapes of ``obs.point_cloud`` (N, 3|6), ``obs.agent_pos`` (S,) and ``action`` (A,)."""

    obs: dict[str, ObsShape]
    action: ActionShape

    @model_validator(mode="after")
    def _keys(self) -> ShapeMeta:
        points, state = self.obs.get("point_cloud"), self.obs.get("agent_pos")
        if points is None or points.type != "point_cloud" or len(points.shape) != 2:
            raise ValueError("obs.point_cloud must be a point_cloud of shape (N, C)")
        if points.shape[1] not in (3, 6) or points.shape[0] < 1:
            raise ValueError(f"obs.point_cloud shape must be (N >= 1, 3 or 6), got {list(points.shape)}")
        if state is None or state.type != "low_dim" or len(state.shape) != 1:
            raise ValueError("obs.agent_pos must be low_dim of shape (S,)")
        if set(self.obs) != {"point_cloud", "agent_pos"}:
            raise ValueError(f"obs keys must be point_cloud and agent_pos, got {sorted(self.obs)}")
        return self

    @classmethod
    def make(cls, num_points: int, state_dim: int, action_dim: int, color: bool = False) -> ShapeMeta:
        return cls(
            obs={
                "point_cloud": ObsShape(shape=(num_points, 6 if color else 3), type="point_cloud"),
                "agent_pos": ObsShape(shape=(state_dim,), type="low_dim"),
            },
            action=ActionShape(shape=(action_dim,)),
        )

    @property
    def num_points(self) -> int:
        return self.obs["point_cloud"].shape[0]

    @property
    def point_channels(self) -> int:
        return self.obs["point_cloud"].shape[1]

    @property
    def state_dim(self) -> int:
        return self.obs["agent_pos"].shape[0]

    @property
    def action_dim(self) -> int:
        return self.action.shape[0]


class PointCloudConfig(_Strict):
    """Which cloud the policy sees: the ``camera`` (wrist or front) and the ``frame`` its xyz are in.

    ``source_points`` is M, the points per raw frame in the data and the environment (training fills it
    in from the dataset); the policy-specific preprocessing then brings each frame to the N points of
    ``shape_meta``.
    """

    camera: Camera = "wrist"
    frame: Frame = "base"
    source_points: int | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _consistent(self) -> PointCloudConfig:
        if self.camera == "front" and self.frame == "cam":
            raise ValueError("the front camera's cloud exists in the base frame only (frame: base)")
        return self


class NoiseSchedulerConfig(_Strict):
    """Arguments of diffusers' ``DDIMScheduler`` (DP3's published values)."""

    num_train_timesteps: int = Field(default=100, ge=1)
    beta_start: float = 0.0001
    beta_end: float = 0.02
    beta_schedule: Literal["squaredcos_cap_v2", "linear", "scaled_linear"] = "squaredcos_cap_v2"
    clip_sample: bool = True
    set_alpha_to_one: bool = True
    steps_offset: int = 0
    prediction_type: Literal["sample", "epsilon"] = "sample"


class PolicyPreset(_Strict):
    """One preset of a policy: ``num_points`` (N) per cloud and the config ``fields`` it sets."""

    num_points: int = Field(ge=1)
    fields: dict[str, Any] = {}


class DiffusionPolicyConfig(_Strict):
    """What every policy (DP3, iDP3) shares: the observation contract, the conditional 1-D UNet and the
    scheduler; each policy is a subclass registered by its ``type`` (``register_policy``).

    The UNet denoises ``horizon`` actions conditioned (FiLM) on the features of ``n_obs_steps`` frames;
    ``n_action_steps`` of them, starting at the last observed frame, are executed.

    A subclass declares ``type`` (its name, as a ``Literal`` default), ``presets`` (one per ``Preset``)
    and, if a cloud in some frame implies other fields, ``frame_fields`` (frame -> fields).
    """

    presets: ClassVar[dict[Preset, PolicyPreset]]
    frame_fields: ClassVar[dict[Frame, dict[str, Any]]] = {}

    shape_meta: ShapeMeta
    points: PointCloudConfig = PointCloudConfig()
    horizon: int = Field(default=16, ge=1)
    n_obs_steps: int = Field(default=2, ge=1)
    n_action_steps: int = Field(default=8, ge=1)
    down_dims: tuple[int, ...] = Field(default=(512, 1024, 2048), min_length=1)
    kernel_size: int = Field(default=5, ge=1)
    n_groups: int = Field(default=8, ge=1)
    diffusion_step_embed_dim: int = Field(default=128, ge=2)
    state_mlp_dims: tuple[int, ...] = Field(default=(64, 64), min_length=1)
    encoder_output_dim: int = Field(default=64, ge=1)
    normalize_points: bool = True
    scheduler: NoiseSchedulerConfig = NoiseSchedulerConfig()
    num_inference_steps: int = Field(default=10, ge=1)
    # the registered name, last so that a subclass's own fields follow it in config.json; a subclass
    # narrows it to its Literal (sound on a frozen model: its line tells pyright so)
    type: str

    @model_validator(mode="after")
    def _unet(self) -> DiffusionPolicyConfig:
        if self.n_obs_steps + self.n_action_steps - 1 > self.horizon:
            raise ValueError("n_obs_steps + n_action_steps - 1 must not exceed horizon")
        factor = 2 ** (len(self.down_dims) - 1)
        if self.horizon % factor:
            raise ValueError(f"horizon must be a multiple of {factor} for {len(self.down_dims)} UNet levels")
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError(f"every down_dims entry must be a multiple of n_groups={self.n_groups}")
        if self.kernel_size % 2 == 0:
            raise ValueError("kernel_size must be odd")
        if self.num_inference_steps > self.scheduler.num_train_timesteps:
            raise ValueError("num_inference_steps must not exceed scheduler.num_train_timesteps")
        return self

    @classmethod
    def from_preset(
        cls: type[Config],
        preset: Preset = "cpu",
        *,
        state_dim: int = 10,
        action_dim: int = 10,
        num_points: int | None = None,
        camera: Camera = "wrist",
        frame: Frame | None = None,
        color: bool = False,
        **overrides: Any,
    ) -> Config:
        """A config of this policy for ``preset`` on ``camera``'s cloud in ``frame`` (default: the
        policy's own); ``overrides`` replace any other field."""
        sizes = cls.presets[preset]
        own: PointCloudConfig = cls.model_fields["points"].default
        view = PointCloudConfig(camera=camera, frame=frame or own.frame)
        meta = ShapeMeta.make(num_points or sizes.num_points, state_dim, action_dim, color)
        fields: dict[str, Any] = {"points": view, **sizes.fields, **cls.frame_fields.get(view.frame, {})}
        return cls(shape_meta=meta, **{**fields, **overrides})


Config = TypeVar("Config", bound=DiffusionPolicyConfig)


@dataclass(frozen=True)
class RegisteredPolicy:
    """A policy of the registry: its ``name`` (its config's ``type``), its ``config`` class, and the
    ``implementation`` module holding its model ``<X>Policy`` (for a config class ``<X>Config``) and
    ``make_processor(config)``, which ``umigen.policy.factory`` imports when it builds one."""

    name: str
    config: type[DiffusionPolicyConfig]
    implementation: str


POLICIES: dict[str, RegisteredPolicy] = {}
"""Every policy by name, in registration order: what the factory builds, the command line offers and
a ``PolicyConfig`` field accepts."""


def register_policy(name: str, implementation: str | None = None) -> Callable[[type[Config]], type[Config]]:
    """Class decorator: register a ``DiffusionPolicyConfig`` subclass as policy ``name`` (LeRobot's
    ``register_subclass``); ``implementation`` defaults to the config class's own module."""

    def register(config: type[Config]) -> type[Config]:
        declared = config.model_fields["type"].default
        if declared != name:
            raise ValueError(f"{config.__name__}.type must default to {name!r}, got {declared!r}")
        if set(config.presets) != set(get_args(Preset)):
            raise ValueError(f"{config.__name__}.presets must be {', '.join(get_args(Preset))}")
        if name in POLICIES and POLICIES[name].config is not config:
            raise ValueError(f"policy {name!r} is already registered by {POLICIES[name].config.__name__}")
        POLICIES[name] = RegisteredPolicy(name, config, implementation or config.__module__)
        return config

    return register


def registered_policy(name: str) -> RegisteredPolicy:
    """The policy registered as ``name``, or ValueError naming the known ones."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; known: {sorted(POLICIES)}")
    return POLICIES[name]


def policy_names() -> tuple[str, ...]:
    """The registered policies' names, in registration order."""
    return tuple(POLICIES)


@register_policy("dp3", implementation="umigen.policy.dp3")
class DP3Config(DiffusionPolicyConfig):
    """DP3 (Ze et al. 2024): per-point MLP ``encoder_dims`` with LayerNorm + ReLU, max-pool, Linear +
    LayerNorm to ``encoder_output_dim``; clouds optionally cropped to ``crop``, then farthest-point
    sampled. The defaults (here and in the shared fields) are DP3's published ones.

    Presets (both keep DP3's point encoder, kernel 5, horizon 16, 2 observation steps, 8 executed
    actions and 100 DDIM training steps; their timings: docs/performance.md):

    | preset    | down_dims         | DDIM steps | points | params (A = S = 10) |
    |-----------|-------------------|------------|--------|---------------------|
    | published | [512, 1024, 2048] | 10         | 512    | 255.2 M             |
    | cpu       | [64, 128, 256]    | 5          | 512    | 5.4 M               |
    """

    presets: ClassVar[dict[Preset, PolicyPreset]] = {
        "published": PolicyPreset(
            num_points=512, fields={"down_dims": (512, 1024, 2048), "num_inference_steps": 10}
        ),
        "cpu": PolicyPreset(num_points=512, fields={"down_dims": (64, 128, 256), "num_inference_steps": 5}),
    }

    type: Literal["dp3"] = "dp3"  # pyright: ignore[reportIncompatibleVariableOverride]
    encoder_dims: tuple[int, ...] = Field(default=(64, 128, 256), min_length=1)
    crop: tuple[Vec3, Vec3] | None = Field(
        default=None, description="workspace box [[x0, y0, z0], [x1, y1, z1]] in the cloud's frame"
    )

    @model_validator(mode="after")
    def _crop(self) -> DP3Config:
        if self.crop is not None and any(lo >= hi for lo, hi in zip(*self.crop, strict=True)):
            raise ValueError(f"crop must be [[x0, y0, z0], [x1, y1, z1]] with lo < hi, got {self.crop}")
        return self


@register_policy("idp3", implementation="umigen.policy.idp3")
class IDP3Config(DiffusionPolicyConfig):
    """iDP3 (Ze et al. 2024b): ``num_stages`` Conv1d stages of width ``encoder_hidden_dim``, each joining
    local and max-pooled global features, on the camera's own view in its frame, in iDP3's order:
    depth clipped to ``depth_range_m``, thinned to one point per ``voxel_m`` voxel, then N points drawn
    at random (anew for every batch and observation). The defaults are iDP3's published ones (its point
    cloud is not normalised, its scheduler has 50 training steps); ``depth_range_m`` is iDP3's range
    for its close-range camera, [0.01, 0.5] m (its head camera's is [0.1, 1.0]): a wrist camera sees
    the fingers at ~4.5 cm, a drawer front at ~2 cm and the table within ~0.35 m, while the floor
    beyond the table edge, the outliers the clip is for, lies past 1 m.

    Presets (both on the wrist camera's own view in the camera frame; a cloud in the base frame has no
    depth clip; their timings: docs/performance.md):

    | preset    | down_dims        | encoder width | DDIM steps | points | params |
    |-----------|------------------|---------------|------------|--------|--------|
    | published | [256, 512, 1024] | 128           | 10         | 4096   | 68.8 M |
    | cpu       | [64, 128, 256]   | 64            | 5          | 512    | 5.9 M  |
    """

    presets: ClassVar[dict[Preset, PolicyPreset]] = {
        "published": PolicyPreset(
            num_points=4096,
            fields={"down_dims": (256, 512, 1024), "num_inference_steps": 10, "encoder_hidden_dim": 128},
        ),
        "cpu": PolicyPreset(
            num_points=512,
            fields={"down_dims": (64, 128, 256), "num_inference_steps": 5, "encoder_hidden_dim": 64},
        ),
    }
    frame_fields: ClassVar[dict[Frame, dict[str, Any]]] = {"base": {"depth_range_m": None}}

    type: Literal["idp3"] = "idp3"  # pyright: ignore[reportIncompatibleVariableOverride]
    points: PointCloudConfig = PointCloudConfig(frame="cam")
    n_action_steps: int = Field(default=15, ge=1)
    down_dims: tuple[int, ...] = Field(default=(256, 512, 1024), min_length=1)
    encoder_output_dim: int = Field(default=128, ge=1)
    normalize_points: bool = False
    scheduler: NoiseSchedulerConfig = NoiseSchedulerConfig(num_train_timesteps=50)
    encoder_hidden_dim: int = Field(default=128, ge=1)
    num_stages: int = Field(default=4, ge=1)
    depth_range_m: tuple[float, float] | None = Field(
        default=(0.01, 0.5), description="camera-frame depth z kept, [near, far]; needs points.frame: cam"
    )
    voxel_m: float = Field(default=0.005, ge=0.0, description="voxel edge for thinning; 0 = off")

    @model_validator(mode="after")
    def _depth(self) -> IDP3Config:
        if self.depth_range_m is not None:
            near, far = self.depth_range_m
            if self.points.frame != "cam":
                raise ValueError("depth_range_m clips camera-frame depth: it needs points.frame: cam")
            if not 0.0 <= near < far:
                raise ValueError(f"depth_range_m must satisfy 0 <= near < far, got {[near, far]}")
        return self


def _either(a: Any, b: Any) -> Any:
    return a | b


@functools.cache
def _tagged_union(configs: tuple[type[DiffusionPolicyConfig], ...]) -> TypeAdapter[DiffusionPolicyConfig]:
    """pydantic's discriminated union (on ``type``) of ``configs``."""
    union: Any = functools.reduce(_either, configs)
    annotated: Any = Annotated  # a value here: the union's members are known only when validating
    return TypeAdapter[DiffusionPolicyConfig](annotated[union, Field(discriminator="type")])


def _registered_config(value: Any) -> DiffusionPolicyConfig:
    """A config of a registered policy, validated by the discriminated union of the registry as it
    stands (its errors name the tag: ``policy.dp3.horizon``)."""
    return _tagged_union(tuple(p.config for p in POLICIES.values())).validate_python(value)


class _RegisteredSchema:
    """The JSON schema of a ``PolicyConfig``: one of the registered configs'."""

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> dict[str, Any]:
        return {"oneOf": [handler(p.config.__pydantic_core_schema__) for p in POLICIES.values()]}


def _registered_name(name: str) -> str:
    registered_policy(name)
    return name


PolicyConfig = Annotated[
    SerializeAsAny[DiffusionPolicyConfig], PlainValidator(_registered_config), _RegisteredSchema()
]
"""A field holding any registered policy's config, chosen by its ``type`` (DP3Config, IDP3Config, …)."""
PolicyName = Annotated[
    str,
    AfterValidator(_registered_name),
    Field(json_schema_extra=lambda schema: schema.update(enum=list(POLICIES))),
]
"""A field naming a registered policy."""


class PolicyFile(_Strict):
    """``config.json`` beside a checkpoint's weights."""

    format: Literal["umigen-policy/1"] = "umigen-policy/1"
    policy: PolicyConfig


class OptimizerConfig(_Strict):
    """AdamW with linear warm-up then cosine decay to zero over the run (DP3's values)."""

    lr: float = Field(default=1e-4, gt=0)
    betas: tuple[float, float] = (0.95, 0.999)
    eps: float = 1e-8
    weight_decay: float = 1e-6
    warmup_steps: int = Field(default=500, ge=0)


class EMAConfig(_Strict):
    """diffusion_policy's EMA: ``decay = 1 - (1 + step / inv_gamma) ** -power``, clamped."""

    power: float = 0.75
    inv_gamma: float = 1.0
    min_value: float = 0.0
    max_value: float = 0.9999


class TrainConfig(_Strict):
    """One training run. ``dataset`` is ``URI``, ``URI@<version number>`` or ``URI@<tag>``.

    ``loader``: ``memory`` reads the needed columns once and slices windows from RAM; ``lance`` takes
    each batch's rows from the dataset (for datasets that do not fit in memory). On a CPU that other
    jobs share, ``num_threads: 1`` is fastest: with 2 threads, a busy core stalls every parallel op
    (docs/performance.md).
    """

    dataset: str = Field(min_length=1)
    out_dir: Path
    policy: PolicyConfig
    episodes: list[str] | None = None
    steps: int = Field(default=3000, ge=1)
    batch_size: int = Field(default=128, ge=1)
    optimizer: OptimizerConfig = OptimizerConfig()
    ema: EMAConfig = EMAConfig()
    checkpoint_every: int = Field(default=500, ge=1)
    log_every: int = Field(default=50, ge=1)
    resume: bool = True
    seed: int = 42
    num_threads: int | None = Field(
        default=None, ge=1, description="torch threads (None: torch's default); use 1 on a shared CPU"
    )
    loader: Literal["memory", "lance"] = "memory"
    device: str = Field(default="cpu", pattern=r"^(cpu|cuda(:\d+)?)$", description="where to train")
    progress: bool = Field(
        default=True, exclude=True, description="show a progress bar (not saved: it changes no result)"
    )


class EvalCell(_Strict):
    """Rollouts of one task on one arm (at one ``placement``, if placed): ``successes`` of ``trials``;
    ``steps`` per trial."""

    task: str
    robot: str
    successes: int = Field(ge=0)
    trials: int = Field(ge=1)
    steps: list[int]
    placement: Placement | None = None

    @property
    def rate(self) -> float:
        return self.successes / self.trials


class EvalReport(_Strict):
    """Success counts of one checkpoint per task × arm (the paper's Tables 1–2), and per placement
    when evaluated at ``placements``."""

    checkpoint: str
    policy: str
    seed: int
    trials: int
    tasks: list[str]
    robots: list[str]
    cells: list[EvalCell]
    wall_s: float
    placements: list[Placement] = []

    def cell(self, task: str, robot: str, placement: Placement | None = None) -> EvalCell:
        for c in self.cells:
            if c.task == task and c.robot == robot and c.placement == placement:
                return c
        at = "" if placement is None else f" at {placement.label}"
        raise KeyError(f"no result for task {task!r} on robot {robot!r}{at}")

    def to_markdown(self) -> str:
        """Tasks (× placements) as rows, arms as columns, ``successes/trials`` in each cell (Table 2's
        layout)."""
        at: list[Placement | None] = list(self.placements) or [None]
        placed = bool(self.placements)
        head = "| Task | " + ("placement (x, y) m | " if placed else "") + " | ".join(self.robots) + " |"
        rule = "|---|" + ("---|" if placed else "") + "---|" * len(self.robots)
        rows = [
            f"| {t} | "
            + (f"{p.label} | " if p is not None else "")
            + " | ".join(f"{self.cell(t, r, p).successes}/{self.cell(t, r, p).trials}" for r in self.robots)
            + " |"
            for t in self.tasks
            for p in at
        ]
        return "\n".join([head, rule, *rows])
