#!/usr/bin/env bash
# Set everything up (scripts/setup.sh), lint with ruff (ruff.toml) and run the whole test suite with pytest.
# The tests run inside a loopback-only network namespace where we can make one
# (root: `unshare -n`; otherwise an unprivileged user namespace, `unshare -rn`), so no
# DDS traffic can leave the machine; every ROS test also sets
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and its own ROS_DOMAIN_ID.
# The tests run on pytest-xdist workers, a test module to a worker: as many as the machine
# has cores, 4 at most (TILT_TEST_WORKERS=N to choose; 0 runs them in this one process).
# Each worker keeps its own block of ROS_DOMAIN_IDs (tests/ros_env.py).
# Extra arguments go to pytest (e.g. scripts/test.sh -k rbf).
set -euo pipefail
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$REPO/scripts/setup.sh"
source "$REPO/scripts/env.sh"
cd "$REPO"
echo "[test] ruff check (ruff.toml)" >&2
python -m ruff check "$REPO"
export TILT_REQUIRE_ROS=1   # the setup installed rclpy: a ROS test must not be skipped
CORES=$(python -c 'import os; print(len(os.sched_getaffinity(0)))')
WORKERS=${TILT_TEST_WORKERS:-$(( CORES < 4 ? CORES : 4 ))}
case "$WORKERS" in
  ''|*[!0-9]*) echo "[test] ERROR: TILT_TEST_WORKERS=$WORKERS is not a number of workers" >&2; exit 2 ;;
esac
if [ "$WORKERS" -gt 1 ]; then
  echo "[test] $WORKERS pytest-xdist workers (TILT_TEST_WORKERS), a test module to a worker" >&2
  # no worker restarts: a restarted worker would have no block of ROS domains of its own
  CMD=(python -m pytest -q -rs -n "$WORKERS" --dist loadfile --max-worker-restart 0 "$@" tests)
else
  CMD=(python -m pytest -q -rs -p no:xdist "$@" tests)
fi
run_isolated() {
  if [ "$(id -u)" = 0 ] && unshare -n true 2>/dev/null; then
    echo "[test] running in a loopback-only network namespace (unshare -n)" >&2
    unshare -n bash -c 'ip link set lo up && exec "$@"' _ "${CMD[@]}"
  elif unshare -rn true 2>/dev/null; then
    echo "[test] running in a loopback-only user+network namespace (unshare -rn)" >&2
    unshare -rn bash -c 'ip link set lo up && exec "$@"' _ "${CMD[@]}"
  else
    echo "[test] WARNING: cannot create a network namespace; relying on ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" >&2
    "${CMD[@]}"
  fi
}
run_isolated
