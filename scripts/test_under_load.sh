#!/usr/bin/env bash
# `make test` while two busy-loop processes occupy both cores: the tests must not depend on the
# machine's speed (timing-sensitive checks run in lockstep or measure in the plant's time).
#
# Usage: scripts/test_under_load.sh [BUILD_DIR]
#   without BUILD_DIR: `make test` (make setup first, then ctest in build/, pytest, integration);
#   with BUILD_DIR: the same three suites against that CMake build folder (no make setup), with
#   SDAMP_BUILD_DIR=BUILD_DIR for pytest and the integration tests.
# Prints the wall time and exits with the tests' status; the busy loops end with the script.
set -euo pipefail
cd "$(dirname "$0")/.."

pids=()
stop_busy() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap stop_busy EXIT
for _ in 1 2; do
  ( while :; do :; done ) &
  pids+=("$!")
done
echo "test_under_load: busy loops ${pids[*]} on $(nproc) core(s); load $(cut -d' ' -f1-3 /proc/loadavg)"

start=$(date +%s)
rc=0
if [ $# -eq 0 ]; then
  make test || rc=$?
else
  build=$(cd "$1" && pwd)
  export SDAMP_BUILD_DIR="$build"
  (cd "$build" && ctest --output-on-failure --no-tests=error -j 2) || rc=$?
  .venv/bin/python -m pytest -q tests/python || rc=$?
  scripts/netns.sh .venv/bin/python -m pytest -q tests/integration || rc=$?
fi
end=$(date +%s)
echo "test_under_load: exit $rc after $((end - start)) s under two busy loops (load $(cut -d' ' -f1-3 /proc/loadavg))"
exit "$rc"
