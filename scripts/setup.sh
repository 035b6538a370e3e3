#!/usr/bin/env bash
# Set up UMIGen on a fresh Debian machine (Python 3.11, CPU only): system libraries, a virtual
# environment in .venv, the CPU build of PyTorch, and the package with every extra. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."

SYSTEM_PACKAGES=(libusb-1.0-0 libegl1 libgl1 libgomp1 libegl-mesa0 libgl1-mesa-dri)
missing=()
for pkg in "${SYSTEM_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
PIP=(.venv/bin/python -m pip install -q --disable-pip-version-check)
.venv/bin/python -c "import torch" 2>/dev/null || "${PIP[@]}" torch==2.13.0
"${PIP[@]}" -e ".[policy,sim,field,scale,viz,rerun,dev]"

# LeRobot's dataset reader, for the interop tests: LeRobot pins another torch and needs torchvision,
# whose PyPI wheel does not load beside the CPU torch above. So LeRobot 0.4.4 (its last release for
# Python 3.11) and the few packages its dataset code imports go, without their dependencies, into
# .venv-lerobot, which the tests put first on PYTHONPATH of our interpreter (tests/interop/lerobot_tool.py).
if [ ! -f .venv-lerobot/.complete ]; then
  "${PIP[@]}" --no-deps --target .venv-lerobot --upgrade lerobot==0.4.4 torchvision==0.28.0 \
    datasets==4.1.1 huggingface-hub==0.35.3 fsspec==2025.9.0 dill==0.4.0 multiprocess==0.70.16 xxhash \
    "pandas<3" av==15.1.0 jsonlines deepdiff orderly-set termcolor "accelerate>=1.10,<2"
  touch .venv-lerobot/.complete
fi
# DP3's own ReplayBuffer (../shared/reference/demogen, when present) in the environment its script makes.
if [ -x ../shared/reference/demogen/setup.sh ] && [ ! -x .venv-demogen/bin/python ]; then
  bash ../shared/reference/demogen/setup.sh .venv-demogen
fi
