#!/usr/bin/env bash
# Idempotent setup: Debian packages, the pinned .venv, sdamp (editable), the reference clips, the CMake build.
# A second run checks each step, does nothing where nothing changed, and says so.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

APT_PACKAGES=(
  cmake g++ make pkg-config ninja-build
  libmujoco-dev liblcm-dev liblcm-bin libeigen3-dev pybind11-dev
  libonnx-dev libprotobuf-dev protobuf-compiler nlohmann-json3-dev libgtest-dev
  libglib2.0-dev libqhull-dev iproute2 util-linux libosmesa6 libegl1 libgl1 ffmpeg
  cyclonedds-dev cyclonedds-tools
  libglfw3-dev xvfb tmux
  python3-dev  # torch.compile (runner.torch_compile_mode, its tests) builds C++ against Python.h
)
PYTHON=${PYTHON:-python3}
VENV="$root/.venv"
STAMP="$root/.setup-stamp"

say() { printf 'setup: %s\n' "$*"; }

# ticking WHAT LOG CMD...: runs CMD with its output into LOG and, while it runs, says every 10 s
# that WHAT is still going (elapsed seconds, and ninja's [done/total] when LOG has one); on
# failure prints LOG. Returns CMD's status.
ticking() {
  local what=$1 log=$2; shift 2
  "$@" >"$log" 2>&1 &
  local pid=$! t0=$SECONDS last=$SECONDS
  while kill -0 "$pid" 2>/dev/null; do
    sleep 1
    if [ $((SECONDS - last)) -ge 10 ]; then
      last=$SECONDS
      local step; step=$(grep -o '^\[[0-9]*/[0-9]*\]' "$log" 2>/dev/null | tail -n1 || true)
      say "$what: still going after $((SECONDS - t0)) s${step:+ $step}"
    fi
  done
  local rc=0; wait "$pid" || rc=$?
  [ $rc -eq 0 ] || cat "$log"
  return $rc
}

# 1. Debian packages (only the missing ones).
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  ticking "apt-get update" /tmp/sdamp_setup_apt.log $SUDO apt-get update -qq
  ticking "apt-get install" /tmp/sdamp_setup_apt.log env DEBIAN_FRONTEND=noninteractive \
    $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  say "Debian packages: all ${#APT_PACKAGES[@]} present"
fi

pip_quiet_now() { "$VENV/bin/pip" install -q --disable-pip-version-check "$@" 2>&1 | { grep -v "^WARNING: Location 'file:" || true; }; return "${PIPESTATUS[0]}"; }
pip_quiet() { ticking "pip install" "$VENV/.setup_pip.log" pip_quiet_now "$@"; }

# 2. The virtual environment with exact pins.
req_hash=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ -x "$VENV/bin/python" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$req_hash" ]; then
  say ".venv: up to date with requirements.txt"
else
  [ -x "$VENV/bin/python" ] || { say "creating .venv"; "$PYTHON" -m venv "$VENV"; }
  say "installing pinned Python packages into .venv (torch first: the CPU build)"
  pip_quiet "$(grep '^torch==' requirements.txt)"
  pip_quiet -r requirements.txt
  echo "$req_hash" > "$STAMP"
fi

# 3. sdamp itself, editable: `import sdamp` in .venv resolves to this checkout's python/train/sdamp.
if "$VENV/bin/python" -c 'import sys, sdamp; sys.exit(0 if sdamp.REPO_ROOT.samefile(sys.argv[1]) else 1)' "$root" 2>/dev/null; then
  say "sdamp: installed editable from this checkout"
else
  say "installing sdamp editable into .venv (pyproject.toml)"
  pip_quiet --no-deps --no-build-isolation -e "$root"
fi

# 4. The reference clips into motions/data/ (verified by SHA-256).
src=${SDAMP_MOTIONS:-}
[ -z "$src" ] && [ -d "$root/../shared/motions/lafan1_g1" ] && src="$root/../shared/motions/lafan1_g1"
if [ -f tools/motions.py ]; then
  if [ -n "$src" ]; then
    "$VENV/bin/python" tools/motions.py fetch --from "$src" --quiet-if-present
  else
    say "motions: SDAMP_MOTIONS unset and ../shared/motions/lafan1_g1 absent; run 'python tools/motions.py fetch' to download"
  fi
fi

# 5. The CMake build (incremental; an up-to-date tree builds nothing).
if [ ! -f build/CMakeCache.txt ]; then
  say "configuring build/"
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPython_EXECUTABLE="$VENV/bin/python" >/dev/null
fi
ticking "build/ (cmake --build, about 2 min from scratch on 2 cores)" build/.setup_build.log cmake --build build || exit 1
if grep -q 'no work to do' build/.setup_build.log; then say "build/: up to date"; else say "build/: built"; fi
say "done"
