# Shared by the background runners (scripts/tables.sh, scripts/spatial.sh); sourced, with $RUN (the
# run's folder, absolute), $PORT (the Prefect server's) and $LOGS set.

# whether the process recorded in $RUN/<name>.pid lives
running() { [ -f "$RUN/$1.pid" ] && kill -0 "$(cat "$RUN/$1.pid")" 2>/dev/null; }

# the run's own Prefect server (database under $RUN/prefect), unless it runs already
start_server() {
  running server && return
  PREFECT_HOME="$RUN/prefect" PREFECT_SERVER_ANALYTICS_ENABLED=false nohup nice -n 10 setsid \
    .venv/bin/python -m prefect server start --host 127.0.0.1 --port "$PORT" > "$LOGS/server.log" 2>&1 &
  echo $! > "$RUN/server.pid"
  for _ in $(seq 120); do
    curl -sf "http://127.0.0.1:$PORT/api/health" > /dev/null && return
    sleep 1
  done
  echo "the Prefect server did not start: see $LOGS/server.log" >&2
  exit 1
}

# stop the named processes' groups (each started with setsid)
stop_all() {
  for name in "$@"; do
    if running "$name"; then
      kill -- "-$(cat "$RUN/$name.pid")" && echo "stopped $name"
    fi
    rm -f "$RUN/$name.pid"
  done
}
