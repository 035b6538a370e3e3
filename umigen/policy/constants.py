"""Names shared by the policy modules: batch keys, dataset columns, checkpoint files, runtime settings."""

from __future__ import annotations

# Batch / observation keys (the ``shape_meta`` contract).
OBS = "obs"
OBS_POINTS = "point_cloud"
OBS_STATE = "agent_pos"
ACTION = "action"

# frames.lance columns (DESIGN.md §6) read for training.
COL_EPISODE = "episode_id"
COL_FRAME = "frame"
FRAMES_TABLE = "frames.lance"
# (camera, frame) -> the point-cloud columns of frames.lance that hold that cloud, the first one the
# dataset has being read. ("wrist", "cam") is the camera's own view: a simulator collection stores it
# as ``wrist_view_cam`` (its ``point_cloud_cam`` is the workspace-cropped base cloud seen from the
# camera); an ingested session's ``point_cloud_cam`` already is the whole view (depth range, voxel, FPS).
POINT_COLUMNS: dict[tuple[str, str], tuple[str, ...]] = {
    ("wrist", "base"): ("point_cloud",),
    ("wrist", "cam"): ("wrist_view_cam", "point_cloud_cam"),
    ("front", "base"): ("front_point_cloud",),
}
# cloud column -> its point-count column: how many leading rows are real (the rest repeat or pad them)
COUNT_COLUMNS: dict[str, str] = {
    "point_cloud": "point_count",
    "point_cloud_cam": "point_count",
    "wrist_view_cam": "wrist_view_count",
    "front_point_cloud": "front_point_count",
}
# (camera, frame) -> (cloud, count) attributes of umigen.sim.SimObservation
SIM_CLOUDS: dict[tuple[str, str], tuple[str, str]] = {
    ("wrist", "base"): ("wrist_cloud", "wrist_count"),
    ("wrist", "cam"): ("wrist_view_cam", "wrist_view_count"),
    ("front", "base"): ("front_cloud", "front_count"),
}
RAW_POINT_CHANNELS = 6  # xyz + rgb 0–255
RGB_SCALE = 255.0

# Checkpoint layout (LeRobot's): <out_dir>/checkpoints/<step:06d>/{pretrained_model,training_state}/...
CHECKPOINT_FORMAT = "umigen-policy/1"
CHECKPOINTS_DIR = "checkpoints"
LAST_FILE = "last"  # text file under CHECKPOINTS_DIR naming the newest complete checkpoint
PRETRAINED_DIR = "pretrained_model"
TRAINING_STATE_DIR = "training_state"
CONFIG_FILE = "config.json"
MODEL_FILE = "model.safetensors"  # EMA weights + normaliser: what inference loads
TRAIN_CONFIG_FILE = "train_config.json"
RAW_MODEL_FILE = "model.safetensors"  # under TRAINING_STATE_DIR: the optimised (non-EMA) weights
OPTIMIZER_STATE_FILE = "optimizer_state.safetensors"
TRAINING_STEP_FILE = "training_step.json"
TRAIN_LOG_FILE = "train_log.jsonl"
PICKLE_SUFFIXES = (".pt", ".pth", ".bin", ".pkl", ".pickle", ".ckpt")

# glibc settings that stop DP3's point-encoder activations from being mmap'ed and unmapped every step
# (faster CPU training steps: docs/performance.md); they only act when set before the process starts.
MALLOC_ENV: dict[str, str] = {"MALLOC_MMAP_MAX_": "0", "MALLOC_TRIM_THRESHOLD_": "100000000000"}
