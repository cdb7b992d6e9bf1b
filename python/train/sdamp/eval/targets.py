"""The release targets, read off an evaluation's metrics: each a number from one condition's
sections, the goal it must meet, and whether it does.

These are the project's targets for a released policy (issue 30 of the tracker: the paper's recipe
must meet them on the release seeds, under both conditions and on both backends). The README's
"Where the shipped policies stand" tables are rendered from them by ``tools/readme_status.py``, so their
numbers are the shipped evaluations', never retyped, and their weak points are the targets missed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

NORMAL_FORWARD_MAX_ERR_MPS = 0.1
FAST_FORWARD_MAX_ERR_MPS = 0.15
TOP_SPEED_CMD_MPS = 3.0
TOP_SPEED_MIN_MPS = 2.85
STRAIGHT_CMDS_MPS = (0.5, 1.0)
MAX_YAW_DRIFT_RPS = 0.03
MAX_LATERAL_DRIFT_MPS = 0.05
MIN_TURN_SHARE = 0.85
GETUP_MIN_RATE = 0.95
GETUP_MIN_LOWER_BOUND = 0.90
GETUP_MIN_RATE_RANDOMIZED = 0.90
GETUP_MAX_MEDIAN_S = 3.0
SEQUENCE_MIN_RATE = 0.95
PUSH_IMPULSE_NS = 50.0
PUSH_MIN_RATE = 0.90
MAX_WALK_LOAD = 0.5
STAND_MIN_DOUBLE_SUPPORT = 0.9
"""Standing still at a zero command (issue 30: "no stepping in place beyond what balance needs"),
measured as the share of time both feet are down in the zero-command forward trial's settled
window (``metrics.gait_stats``' double_support_fraction, at the physics rate): a robot that
stands has both feet down, and 0.9 leaves a tenth of the time for corrective steps."""


@dataclass(frozen=True)
class Target:
    """One release target.

    Attributes:
        label: what is measured, for the table.
        goal: the goal in words (``<= 0.1``).
        value: the measured number of one condition's sections (None when absent).
        ok: whether a number meets the goal.
        conditions: the conditions the target applies to.
        text: the number as the table shows it (default: 3 decimals).
    """

    label: str
    goal: str
    value: Callable[[dict], float | None]
    ok: Callable[[float], bool]
    conditions: tuple[str, ...] = ("nominal", "randomized")
    text: Callable[[dict, float], str] | None = None


def _worst_forward(m: dict, mode: str) -> float | None:
    per = (m.get("tracking_summary", {}).get(mode) or {}).get("per_command") or []
    errs = [c["err_vx_worst_mps"] for c in per if c["err_vx_worst_mps"] is not None]
    return max(errs) if len(errs) == len(per) and per else None


def _straight(m: dict, key: str) -> float | None:
    vals = [abs(t[key]) for t in m.get("tracking", []) if t["mode"] == "normal" and t["cmd_vy"] == 0.0
            and t["cmd_wz"] == 0.0 and t["cmd_vx"] in STRAIGHT_CMDS_MPS and t.get(key) is not None]
    return max(vals) if vals else None


def _top_speed(m: dict) -> float | None:
    v = [t["mean_vx_mps"] for t in m.get("tracking", []) if t["mode"] == "fast" and t["cmd_vx"] == TOP_SPEED_CMD_MPS
         and t["mean_vx_mps"] is not None]
    return min(v) if v else None


def _turn(m: dict) -> float | None:
    v = [t["mean_wz_rps"] / t["cmd_wz"] for t in m.get("tracking", []) if t["cmd_wz"] != 0.0
         and t["mean_wz_rps"] is not None]
    return min(v) if v else None


def _getup(m: dict, key: str) -> float | None:
    a = m.get("recovery", {}).get("all") or {}
    if key == "lower":
        return (a.get("ci95") or [None])[0]
    return a.get(key)


def _push(m: dict) -> float | None:
    e = [x for x in m.get("push", {}).get("by_impulse", []) if x["impulse_ns"] == PUSH_IMPULSE_NS]
    return e[0]["survival_rate"] if e else None


def _standing(m: dict) -> float | None:
    v = [g["stats"].get("double_support_fraction") for g in m.get("gait", []) if g.get("mode") == "normal"
         and g.get("cmd_vx") == 0.0 and g.get("survived") and (g.get("stats") or {}).get("double_support_fraction") is not None]
    return min(v) if v else None


def _load(m: dict) -> float | None:
    v = [x["walk_mean"] for x in (m.get("load") or {}).values() if x.get("walk_mean") is not None]
    return max(v) if v else None


def _load_text(m: dict, v: float) -> str:
    j = next(j for j, x in m["load"].items() if x.get("walk_mean") == v)
    return f"{v:.3f} ({j})"


def _rate_text(section: Callable[[dict], dict | None], ci: str = "ci95"):
    def text(m: dict, v: float) -> str:
        s = section(m) or {}
        lo_hi = s.get(ci)
        return f"{v:.3f}" + (f" [{lo_hi[0]:.3f}, {lo_hi[1]:.3f}]" if lo_hi else "")
    return text


def _push_section(m: dict) -> dict | None:
    return next((x for x in m.get("push", {}).get("by_impulse", []) if x["impulse_ns"] == PUSH_IMPULSE_NS), None)


TARGETS = (
    Target("forward, normal mode: worst \\|mean vx - cmd\\| of -0.5, 0, 0.5, 1.0 m/s (m/s)",
           f"<= {NORMAL_FORWARD_MAX_ERR_MPS}", lambda m: _worst_forward(m, "normal"),
           lambda v: v <= NORMAL_FORWARD_MAX_ERR_MPS),
    Target("forward, fast mode: worst \\|mean vx - cmd\\| of -1.5 ... 3.0 m/s (m/s)",
           f"<= {FAST_FORWARD_MAX_ERR_MPS}", lambda m: _worst_forward(m, "fast"),
           lambda v: v <= FAST_FORWARD_MAX_ERR_MPS),
    Target(f"speed reached at a {TOP_SPEED_CMD_MPS} m/s command (m/s)", f">= {TOP_SPEED_MIN_MPS}", _top_speed,
           lambda v: v >= TOP_SPEED_MIN_MPS, ("nominal",)),
    Target("walking straight 0.5 / 1.0 m/s: worst \\|yaw drift\\| (rad/s)", f"<= {MAX_YAW_DRIFT_RPS}",
           lambda m: _straight(m, "yaw_drift_rps"), lambda v: v <= MAX_YAW_DRIFT_RPS),
    Target("walking straight 0.5 / 1.0 m/s: worst \\|lateral drift\\| (m/s)", f"<= {MAX_LATERAL_DRIFT_MPS}",
           lambda m: _straight(m, "lateral_drift_mps"), lambda v: v <= MAX_LATERAL_DRIFT_MPS),
    Target("turning: least share reached of a +-1 rad/s command", f">= {MIN_TURN_SHARE}", _turn,
           lambda v: v >= MIN_TURN_SHARE),
    Target("getting up from the held-out bank: success [95 % CI]", f">= {GETUP_MIN_RATE}",
           lambda m: _getup(m, "success_rate"), lambda v: v >= GETUP_MIN_RATE, ("nominal",),
           _rate_text(lambda m: m.get("recovery", {}).get("all"))),
    Target("getting up: Wilson 95 % lower bound", f">= {GETUP_MIN_LOWER_BOUND}", lambda m: _getup(m, "lower"),
           lambda v: v >= GETUP_MIN_LOWER_BOUND, ("nominal",)),
    Target("getting up, randomized: success [95 % CI]", f">= {GETUP_MIN_RATE_RANDOMIZED}",
           lambda m: _getup(m, "success_rate"), lambda v: v >= GETUP_MIN_RATE_RANDOMIZED, ("randomized",),
           _rate_text(lambda m: m.get("recovery", {}).get("all"))),
    Target("getting up: median time (s)", f"<= {GETUP_MAX_MEDIAN_S}", lambda m: _getup(m, "median_time_s"),
           lambda v: v <= GETUP_MAX_MEDIAN_S),
    Target("sequences lying -> walk -> run -> walk: success [95 % CI]", f">= {SEQUENCE_MIN_RATE}",
           lambda m: (m.get("sequences") or {}).get("success_rate"), lambda v: v >= SEQUENCE_MIN_RATE,
           text=_rate_text(lambda m: m.get("sequences"))),
    Target(f"push {PUSH_IMPULSE_NS:g} N s while walking 1 m/s: no fall [95 % CI]", f">= {PUSH_MIN_RATE}", _push,
           lambda v: v >= PUSH_MIN_RATE, text=_rate_text(_push_section, "survival_ci95")),
    Target("walking: highest mean \\|tau\\| / limit of a joint", f"<= {MAX_WALK_LOAD}", _load,
           lambda v: v <= MAX_WALK_LOAD, text=_load_text),
    Target("standing at a zero command: share of time with both feet down", f">= {STAND_MIN_DOUBLE_SUPPORT}",
           _standing, lambda v: v >= STAND_MIN_DOUBLE_SUPPORT),
)


def cell(t: Target, m: dict | None) -> tuple[str, bool | None]:
    """(the table's text, met?) of one target on one condition's sections; ("-", None) where the
    number is absent or the target does not apply."""
    v = None if m is None else t.value(m)
    if v is None:
        return "-", None
    return (t.text(m, v) if t.text else f"{v:.3f}"), bool(t.ok(v))
