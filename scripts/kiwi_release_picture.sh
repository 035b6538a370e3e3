#!/usr/bin/env bash
# docs/images/kiwi_release.png: the bundled Kiwi example, source beside one generated placement (kiwi +5 cm
# in x, plate +3 cm in y), before (26), at (32) and after (38) the gripper opens: the released kiwi
# stays on the moved plate. Run from anywhere; it writes under runs/examples and docs/images.
set -euo pipefail
cd "$(dirname "$0")/.."
UMIGEN=.venv/bin/umigen
$UMIGEN ingest examples/session/kiwi_demo --out runs/examples/recorded --points 1024
$UMIGEN generate examples/specs/kiwi_quick.yaml --out runs/examples/generated
$UMIGEN viz episode runs/examples/generated --episode kiwi-quick-kiwi_demo-p000-q0 \
  --frame 26 --frame 32 --frame 38 --out docs/images/kiwi_release.png
