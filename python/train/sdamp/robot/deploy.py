"""Defaults of the deploy stack (g1_fsm, g1_sim) that the Python side also reads: the one place
they are typed.

``tools/make_cpp_headers.py`` writes them into ``cpp/common/g1_deploy_defaults.h``, from which
g1_fsm and g1_sim take their defaults, and ``tests/python/test_bundle.py`` checks that the
committed header equals the generator's output. Only the deploy stack's own settings live here;
what a policy was trained with (timing, gains, command ranges) crosses in the policy bundle.
"""

from __future__ import annotations

FSM_RATE_LIMIT: tuple[float, float, float] = (1.0, 0.5, 1.0)
"""g1_fsm's command rate limit, largest change of the command per second on each axis
(vx, vy, wz): m/s^2, m/s^2, rad/s^2 (C++ ``fsm::RateLimit``)."""

FSM_STALE_LIMIT_US = 50_000
"""g1_fsm faults to DAMP when its newest low state is older than this, us (``FsmOptions``)."""

SIM_DT_S = 0.002
"""g1_sim's physics substep without ``--dt``, s (replaces the MJCF's timestep)."""

SIM_CONTROL_PERIOD_S = 0.02
"""g1_sim's ``--control-period`` default: simulated time per low state in lockstep and freerun, s."""

SIM_COMMAND_TIMEOUT_S = 0.05
"""g1_sim's ``--command-timeout`` default: a command older than this (simulated time) makes the
motors limp, s."""

FSM_SYNC_WALL_LIMIT_US = 1_000_000
"""g1_fsm ``--sync``: staleness is measured in the plant's time (the low state's ``utime``); this
wall-clock bound, us, catches a dead or frozen plant: no low state with a new ``seq`` for longer
-> DAMP (``FsmOptions::sync_wall_limit_us``)."""

FSM_OPERATOR_QUEUE_SIZE = 256
"""g1_fsm: operator inputs (state requests, fast-mode requests, e-stops) held between two ticks.
Set points coalesce (the newest wins) and never take a slot of their own after a request; an
input that finds the queue full damps (``FAULT_OPERATOR_OVERFLOW``)."""

BUNDLE_JSON_MAX_BYTES = 16 * 1024 * 1024
"""Policy bundle: largest ``bundle.json`` both loaders read, bytes."""

BUNDLE_ONNX_MAX_BYTES = 256 * 1024 * 1024
"""Policy bundle: largest ONNX file both loaders read, bytes."""

BUNDLE_JSON_MAX_DEPTH = 32
"""Policy bundle: deepest nesting of arrays and objects in ``bundle.json`` (the schema needs 5)."""
