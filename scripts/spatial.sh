#!/usr/bin/env bash
# The spatial-generalisation experiment (docs/experiments.md) in the background, task after task (Lift
# first: its result lands first), niced, against one Prefect server (dashboard on
# http://127.0.0.1:$PORT), writing docs/results/spatial_<task>.{json,md,png} as each task finishes.
#
#   bash scripts/spatial.sh start    # start what is not running; finished stages are cached, an
#                                    # interrupted training resumes from its last checkpoint
#   bash scripts/spatial.sh status   # what runs, the last lines of its log, the reports so far
#   bash scripts/spatial.sh stop     # stop the run and the server
#
# The run keeps its datasets, specs, checkpoints, cached task results, Prefect database and logs under
# $SPATIAL_RUN_DIR (default runs/spatial). $SPATIAL_TASKS (default "Lift CloseDrawer PickPlaceCan")
# picks the tasks; extra arguments of every task's command come from $SPATIAL_ARGS (e.g.
# "--steps 2000 --workers 2").
set -euo pipefail
cd "$(dirname "$0")/.."

RUN=$(realpath -m "${SPATIAL_RUN_DIR:-runs/spatial}")
PORT=${SPATIAL_PREFECT_PORT:-4214}
LOGS="$RUN/logs"
UMIGEN="$PWD/.venv/bin/umigen"
read -r -a TASKS <<< "${SPATIAL_TASKS:-Lift CloseDrawer PickPlaceCan}"
read -r -a EXTRA <<< "${SPATIAL_ARGS:-}"
mkdir -p "$LOGS"

# shellcheck source=scripts/background.sh
source scripts/background.sh  # (the working directory is the repository, above)

run_commands() {
  local commands=()
  for task in "${TASKS[@]}"; do
    commands+=("$UMIGEN experiment spatial --task $task --work-dir $RUN --results $RUN/results ${EXTRA[*]}")
  done
  local IFS=';'
  echo "${commands[*]}"
}

start_run() {
  running run && { echo "the run goes on (pid $(cat "$RUN/run.pid"))"; return; }
  PREFECT_API_URL="http://127.0.0.1:$PORT/api" MUJOCO_GL=egl nohup nice -n 10 setsid \
    bash -c "$(run_commands)" >> "$LOGS/run.log" 2>&1 &
  echo $! > "$RUN/run.pid"
  echo "started (pid $!, log $LOGS/run.log, dashboard http://127.0.0.1:$PORT)"
}

stop() { stop_all run server; }

status() {
  for name in server run; do
    if running "$name"; then echo "$name: running (pid $(cat "$RUN/$name.pid"))"; else echo "$name: stopped"; fi
  done
  echo "--- log:"
  grep -E '^\[[0-9:]+\]|^error|^docs/' "$LOGS/run.log" 2>/dev/null | tail -n 12 || true
  for task in "${TASKS[@]}"; do
    [ -f "docs/results/spatial_$task.md" ] && sed -n '/^## Success per evaluated point/,/^## The VAO-on/p' \
      "docs/results/spatial_$task.md" | head -n -1
  done
  return 0
}

case "${1:-status}" in
  start) start_server; start_run ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|status|stop" >&2; exit 2 ;;
esac
