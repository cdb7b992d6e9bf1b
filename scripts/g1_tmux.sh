#!/usr/bin/env bash
# Try the deploy stack by hand: g1_sim, g1_fsm and a status view (tools/fsm_watch.py) in one tmux
# session, all inside ONE private network namespace (scripts/netns.sh), so they hear each other
# and nothing leaves the machine. Type robot keys in the g1_fsm pane (it starts focused), plant
# keys (Shift+letter) in the g1_sim pane; Ctrl-b then an arrow moves between panes (or click).
#
# usage: scripts/g1_tmux.sh [--policy DIR] [--scenario NAME] [--viewer] [--detach] [--socket NAME]
#   --policy DIR     policy bundle (default: the default policy, sdamp.DEFAULT_POLICY)
#   --scenario NAME  g1_sim's start (default supine; see g1_sim --help)
#   --viewer         open g1_sim's viewer window (needs a display: DISPLAY set)
#   --detach         start the session but do not attach (attach: tmux -L SOCKET attach -t g1)
#   --socket NAME    tmux server socket name (default sdamp-g1; a server of its own, so the
#                    panes are started inside the namespace, not by an existing tmux server)
# Quit: Ctrl-C in the g1_fsm pane (damps first), Shift+Q in the g1_sim pane, or
#       tmux -L sdamp-g1 kill-server.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
policy= scenario=supine viewer=--headless attach=1 socket=sdamp-g1
while [ $# -gt 0 ]; do
  case $1 in
    --policy) policy=${2:?--policy needs a directory}; shift 2 ;;
    --scenario) scenario=${2:?--scenario needs a name}; shift 2 ;;
    --viewer) viewer=--viewer; shift ;;
    --detach) attach=0; shift ;;
    --socket) socket=${2:?--socket needs a name}; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "g1_tmux: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build=${SDAMP_BUILD_DIR:-$root/build}
sim=$build/cpp/sim/g1_sim fsm=$build/cpp/fsm/g1_fsm py=$root/.venv/bin/python
for f in "$sim" "$fsm"; do [ -x "$f" ] || { echo "g1_tmux: $f is not built (run make build, or set SDAMP_BUILD_DIR)" >&2; exit 2; }; done
[ -x "$py" ] || { echo "g1_tmux: $py missing (run make setup)" >&2; exit 2; }
[ -n "$policy" ] || policy=$("$py" -c 'import sdamp; print(sdamp.DEFAULT_POLICY)')
[ -f "$policy/bundle.json" ] || { echo "g1_tmux: --policy $policy has no bundle.json" >&2; exit 2; }
command -v tmux >/dev/null || { echo "g1_tmux: tmux is not installed (make setup installs it)" >&2; exit 2; }
if [ "${SDAMP_IN_NETNS:-}" != 1 ]; then exec scripts/netns.sh "$0" --policy "$policy" --scenario "$scenario" \
  $([ "$viewer" = --viewer ] && echo --viewer) $([ $attach = 0 ] && echo --detach) --socket "$socket"; fi

t="tmux -L $socket"
if $t has-session -t g1 2>/dev/null; then
  echo "g1_tmux: a session g1 already runs on socket $socket: tmux -L $socket attach -t g1 (or kill-server)" >&2
  exit 2
fi
unset TMUX
q() { printf '%q ' "$@"; }
$t new-session -d -s g1 -x 200 -y 50 -n g1 "$(q "$fsm" --policy "$policy"); echo 'g1_fsm exited'; read -r"
$t set-option -t g1 remain-on-exit on >/dev/null
$t set-option -t g1 mouse on >/dev/null
$t split-window -v -t g1:0.0 -l 14 "$(q "$sim" --realtime --scenario "$scenario" "$viewer"); echo 'g1_sim exited'; read -r"
$t split-window -h -t g1:0.1 "$(q "$py" tools/fsm_watch.py)"
$t select-pane -t g1:0.0
echo "g1_tmux: session g1 on tmux socket $socket, inside one network namespace: g1_fsm (top, focused),"
echo "g1_tmux: g1_sim (bottom left), tools/fsm_watch.py (bottom right). Attach: tmux -L $socket attach -t g1"
if [ $attach = 1 ]; then exec $t attach -t g1; fi
