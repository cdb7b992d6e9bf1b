#!/usr/bin/env bash
# Run a command in a private network namespace with only loopback, multicast routed to lo,
# so LCM traffic never leaves the machine: scripts/netns.sh CMD [ARGS...]
set -euo pipefail
if [ "${SDAMP_IN_NETNS:-}" = 1 ]; then exec "$@"; fi
exec unshare --net -- env SDAMP_IN_NETNS=1 bash -c '
  ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' netns "$@"
