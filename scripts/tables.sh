#!/usr/bin/env bash
# The paper's Tables 1 and 2 on a 2-core CPU, in the background: two lanes of `umigen experiment tables`
# (one process and one torch thread each: bench/policy.py section 2), niced, against one Prefect server
# (dashboard on http://127.0.0.1:$PORT), writing docs/results/tables.{json,md} as each cell finishes.
#
#   bash scripts/tables.sh start    # start what is not running; recorded cells are skipped, an
#                                   # interrupted training resumes from its last checkpoint
#   bash scripts/tables.sh status   # what runs, each lane's last lines, Table 1 and 2 so far
#   bash scripts/tables.sh stop     # stop the lanes and the server
#
# Lane A: Lift, PickPlaceCan, then NutAssemblySquare's W-DP3 (and its Table 2 arms); lane B: CloseDrawer,
# Stack, then NutAssemblySquare's G-DP3 and W-IDP3 (the lanes wait for each other's collection of it).
# The run keeps its datasets, checkpoints, cached task results, Prefect database and logs under
# $TABLES_RUN_DIR (default runs/tables). Extra arguments of every lane's command come from $TABLES_ARGS
# (e.g. "--steps 3000").
set -euo pipefail
cd "$(dirname "$0")/.."

RUN=$(realpath -m "${TABLES_RUN_DIR:-runs/tables}")
PORT=${TABLES_PREFECT_PORT:-4213}
LOGS="$RUN/logs"
UMIGEN="$PWD/.venv/bin/umigen"
read -r -a EXTRA <<< "${TABLES_ARGS:-}"
mkdir -p "$LOGS"

lane_commands() {
  local common=("$UMIGEN" experiment tables --work-dir "$RUN" --results "$RUN/results" "${EXTRA[@]}")
  case "$1" in
    a) echo "${common[*]} --tasks Lift,PickPlaceCan && ${common[*]} --tasks NutAssemblySquare --configs W-DP3" ;;
    b) echo "${common[*]} --tasks CloseDrawer,Stack && ${common[*]} --tasks NutAssemblySquare --configs G-DP3,W-IDP3" ;;
  esac
}

# shellcheck source=scripts/background.sh
source scripts/background.sh  # (the working directory is the repository, above)

start_lane() {
  running "lane-$1" && { echo "lane $1 runs (pid $(cat "$RUN/lane-$1.pid"))"; return; }
  PREFECT_API_URL="http://127.0.0.1:$PORT/api" nohup nice -n 10 setsid bash -c "$(lane_commands "$1")" \
    >> "$LOGS/lane-$1.log" 2>&1 &
  echo $! > "$RUN/lane-$1.pid"
  echo "lane $1 started (pid $!, log $LOGS/lane-$1.log)"
}

stop() { stop_all lane-a lane-b server; }

status() {
  for name in server lane-a lane-b; do
    if running "$name"; then echo "$name: running (pid $(cat "$RUN/$name.pid"))"; else echo "$name: stopped"; fi
  done
  for lane in a b; do
    echo "--- lane $lane:"
    grep -E '^\[[0-9:]+\]|cells recorded|^failed|^error' "$LOGS/lane-$lane.log" 2>/dev/null | tail -n 6 || true
  done
  sed -n '/^## Table 1/,/^## Cells/p' docs/results/tables.md 2>/dev/null | head -n -1 || true
}

case "${1:-status}" in
  start) start_server; start_lane a; start_lane b ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|status|stop" >&2; exit 2 ;;
esac
