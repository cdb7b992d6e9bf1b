"""metrics.json, report.md and the PNG plots of an evaluation (matplotlib, Agg backend).

Floats go into metrics.json unrounded (``json.dump``); only report.md's tables round for reading.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sdamp.eval import fsm_states
from sdamp.eval import metrics as M
from sdamp.eval.rollout import Rollout
from sdamp.eval.targets import PUSH_IMPULSE_NS
from sdamp.robot import standing as ST


def write_metrics(path: Path, metrics: dict) -> None:
    """metrics.json with exact floats (allow_nan=False: a NaN is a bug, not a value)."""
    path.write_text(json.dumps(metrics, indent=1, allow_nan=False) + "\n")


def save_rollouts(path: Path, rollouts: list[Rollout]) -> None:
    """All rollouts in one compressed npz: key ``<name>/<field>``."""
    arrays = {}
    for r in rollouts:
        for k in ("t_s", "base_pos_w", "base_quat_wxyz", "base_lin_vel_w", "base_ang_vel_b", "foot_contact",
                  "foot_pos_w", "cmd", "cmd_requested", "mode", "fsm_state", "support_substeps", "joint_pos",
                  "joint_vel", "joint_tau", "nonfoot_force_max_n"):
            if getattr(r, k) is not None:
                arrays[f"{r.name}/{k}"] = getattr(r, k)
    np.savez_compressed(path, **arrays)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def criteria(metrics: dict) -> ST.CriteriaCfg:
    """The criteria an evaluation was judged by (its metrics' ``criteria``; default: CriteriaCfg())."""
    return ST.CriteriaCfg(**metrics.get("criteria", {}))


def stand_rule(cfg: ST.CriteriaCfg, short: bool = False) -> str:
    """The standing-up success of ``cfg`` in words (``short``: height, tilt and hold only)."""
    if short:
        return f"{cfg.stand_height_m:g} m, {cfg.stand_tilt_deg:g} deg, {cfg.stand_hold_s:g} s"
    return (f"pelvis >= {cfg.stand_height_m:g} m and tilt <= {cfg.stand_tilt_deg:g} deg held {cfg.stand_hold_s:g} s, "
            f"within {cfg.stand_horizon_s:g} s")


def host_rule(cfg: ST.CriteriaCfg, short: bool = False) -> str:
    """HoST's standing-up success of ``cfg`` in words (``short``: the two heights only)."""
    if short:
        return f"{cfg.host_high_m:g} m / {cfg.host_low_m:g} m"
    return f"height ever > {cfg.host_high_m:g} m, never < {cfg.host_low_m:g} m after"


def _fmt(x, nd=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.{nd}f}"


def plot_tracking(metrics: dict, out: Path) -> Path:
    """Mean measured forward speed against the command (forward checks), error bars = err_mps."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    tr = [t for t in metrics["tracking"] if t["cmd_vy"] == 0.0 and t["cmd_wz"] == 0.0]
    for mode, c in (("normal", "tab:blue"), ("fast", "tab:orange")):
        pts = [t for t in tr if t["mode"] == mode and t["mean_vx_mps"] is not None]
        if pts:
            x = [t["cmd_vx"] for t in pts]
            ax[0].errorbar(x, [t["mean_vx_mps"] for t in pts], yerr=[t["err_mps"] for t in pts], fmt="o", color=c,
                           label=mode, capsize=3)
            ax[1].scatter(x, [t["err_mps"] for t in pts], color=c, label=mode,
                          marker="o")
            for t in pts:
                if not t["survived"]:
                    ax[1].scatter([t["cmd_vx"]], [t["err_mps"]], color="red", marker="x", s=80)
    lim = [-1.7, 3.2]
    ax[0].plot(lim, lim, "k--", lw=0.8, label="ideal")
    ax[0].set_xlabel("commanded vx (m/s)")
    ax[0].set_ylabel("measured vx, body frame (m/s)")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"forward tracking (after {criteria(metrics).settle_s:g} s settle)")
    ax[1].set_xlabel("commanded vx (m/s)")
    ax[1].set_ylabel("mean |v_xy - cmd| (m/s)")
    ax[1].set_title("tracking error (x = fell)")
    fig.tight_layout()
    p = out / "tracking.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def plot_time_to_stand(metrics: dict, out: Path) -> Path:
    """Distribution of the time to stand per start pose, and success rates (ours and HoST's)."""
    plt = _plt()
    cfg = criteria(metrics)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    poses = list(metrics["recovery"])
    data = [[x for x in metrics["recovery"][p]["times_s"] if x is not None] for p in poses]
    for i, (p, d) in enumerate(zip(poses, data)):
        if d:
            ax[0].scatter(np.full(len(d), i) + np.linspace(-0.15, 0.15, len(d)), d, s=12)
            ax[0].boxplot([d], positions=[i], widths=0.5)
    ax[0].set_xticks(range(len(poses)), poses)
    ax[0].set_ylabel("time to stand (s)")
    ax[0].set_ylim(0, cfg.stand_horizon_s)
    ax[0].set_title("time to stand (successful trials)")
    x = np.arange(len(poses))
    ax[1].bar(x - 0.2, [metrics["recovery"][p]["success_rate"] for p in poses], 0.4, label=f"ours ({stand_rule(cfg, short=True)})")
    ax[1].bar(x + 0.2, [metrics["recovery"][p]["host_success_rate"] for p in poses], 0.4, label=f"HoST ({host_rule(cfg, short=True)})")
    ax[1].set_xticks(x, poses)
    ax[1].set_ylim(0, 1.05)
    ax[1].set_ylabel("success rate")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    p = out / "time_to_stand.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def plot_gait(metrics: dict, rollouts: dict[str, Rollout], out: Path) -> Path:
    """Support fractions, stride length and cadence against speed; contact diagrams of a walk
    (1.0 m/s) and a run (2.5 m/s) window when those trials exist."""
    plt = _plt()
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    g = [x for x in metrics["gait"] if x["stats"] is not None and "double_support_fraction" in x["stats"]]

    def stat(x: dict, key: str) -> float:
        return x["stats"][key] if x["stats"].get(key) is not None else np.nan

    # One line per mode, its points in speed order (trial order joins normal and fast points
    # back and forth); several trials at one speed are averaged.
    modes = sorted({x.get("mode", "normal") for x in g})
    ax2 = ax[0, 1].twinx() if g else None
    for k, mode in enumerate(modes):
        vs = sorted({x["cmd_vx"] for x in g if x.get("mode", "normal") == mode})

        def mean_at(key: str) -> list[float]:
            out = []
            for v in vs:
                vals = [stat(x, key) for x in g if x.get("mode", "normal") == mode and x["cmd_vx"] == v]
                vals = [y for y in vals if not np.isnan(y)]
                out.append(float(np.mean(vals)) if vals else np.nan)
            return out
        ls = ("-", ":")[k % 2]
        ax[0, 0].plot(vs, mean_at("double_support_fraction"), "o" + ls, color="tab:blue", label=f"double support, {mode}")
        ax[0, 0].plot(vs, mean_at("flight_fraction"), "s" + ls, color="tab:orange", label=f"flight, {mode}")
        ax[0, 1].plot(vs, mean_at("stride_length_m"), "o" + ls, color="tab:blue", label=f"stride length (m), {mode}")
        ax2.plot(vs, mean_at("cadence_spm"), "s" + ls, color="tab:red", label=f"cadence (steps/min), {mode}")
    if g:
        ax[0, 0].legend(fontsize=8)
        ax[0, 1].legend(fontsize=8, loc="upper left")
        ax2.set_ylabel("cadence (steps/min)", color="tab:red")
    ax[0, 0].set_xlabel("commanded vx (m/s)")
    ax[0, 0].set_ylabel("share of time")
    ax[0, 0].set_title("support phases (surviving trials)")
    ax[0, 1].set_xlabel("commanded vx (m/s)")
    ax[0, 1].set_ylabel("stride length (m)")
    ax[0, 1].set_title("stride")
    for axi, (label, vx, mode) in zip(ax[1], (("walk", 1.0, "normal"), ("run", 2.5, "fast"))):
        r = next((r for n, r in rollouts.items() if n.startswith(f"track_{mode}_vx{vx:+.1f}_vy+0.0_wz+0.0")), None)
        axi.set_title(f"foot contacts, {label} {vx} m/s")
        axi.set_xlabel("t (s)")
        if r is None:
            continue
        for f, nm in enumerate(("left", "right")):
            c = r.foot_contact[:, f]
            axi.fill_between(r.t_s, f + 0.1, f + 0.9, where=c, step="post", color=("tab:blue", "tab:green")[f])
        axi.set_yticks([0.5, 1.5], ["left", "right"])
        axi.set_xlim(r.t_s[0], r.t_s[-1])
    fig.tight_layout()
    p = out / "gait.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def plot_gate(metrics: dict, out: Path) -> Path:
    """Histogram of |g_z + 1| over all samples with the gate threshold."""
    plt = _plt()
    g = metrics["gate"]
    fig, ax = plt.subplots(figsize=(6, 4))
    e = np.asarray(g["bin_edges"])
    ax.bar(e[:-1], g["counts"], width=np.diff(e), align="edge", color="tab:gray")
    ax.axvline(g["threshold"], color="red", ls="--", label=f"threshold {g['threshold']}")
    ax.set_yscale("log")
    ax.set_xlabel("|g_z + 1|")
    ax.set_ylabel("samples")
    sr = g["share_rec"]
    ax.set_title(f"gate signal, all rollouts (rec share {_fmt(sr)})")
    ax.legend()
    fig.tight_layout()
    p = out / "gate_hist.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def plot_timeline(r: Rollout, out_file: Path, cfg: ST.CriteriaCfg, title: str = "") -> Path:
    """Sequence timeline: command and measured forward speed, pelvis height (with cfg's standing
    height), gate branch (cfg's threshold), FSM state."""
    plt = _plt()
    threshold = cfg.gate_threshold
    g = M.projected_gravity(r.base_quat_wxyz)
    gate = M.gate_signal(g[:, 2])
    vb = M.quat_rotate_inverse(r.base_quat_wxyz, r.base_lin_vel_w)
    fig, ax = plt.subplots(4, 1, figsize=(11, 8), sharex=True)
    ax[0].plot(r.t_s, r.cmd_requested[:, 0], "k--", lw=1, label="operator vx")
    ax[0].plot(r.t_s, r.cmd[:, 0], "tab:blue", lw=1.5, label="command to policy")
    ax[0].plot(r.t_s, vb[:, 0], "tab:orange", lw=1, label="measured vx (body)")
    ax[0].set_ylabel("m/s")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[1].plot(r.t_s, r.base_pos_w[:, 2], "tab:green")
    ax[1].axhline(cfg.stand_height_m, color="gray", ls=":", lw=1)
    ax[1].set_ylabel("pelvis height (m)")
    ax[2].plot(r.t_s, gate, "tab:purple", lw=1)
    ax[2].axhline(threshold, color="red", ls="--", lw=1)
    ax[2].fill_between(r.t_s, 0, 2, where=gate > threshold, step="post", color="red", alpha=0.15, label="rec branch")
    ax[2].set_ylabel("|g_z + 1|")
    ax[2].set_ylim(0, 2)
    ax[2].legend(fontsize=8, loc="upper right")
    ax[3].step(r.t_s, r.fsm_state, where="post")
    ax[3].set_yticks(list(fsm_states.NAMES), list(fsm_states.NAMES.values()))
    ax[3].set_ylim(0.5, 5.5)
    ax[3].set_xlabel("t (s)")
    ax[3].set_ylabel("FSM state")
    for t, txt in r.events:
        for a in ax:
            a.axvline(t, color="k", lw=0.5, alpha=0.3)
        ax[0].annotate(txt, (t, ax[0].get_ylim()[1]), fontsize=7, rotation=90, va="top")
    fig.suptitle(title or r.name)
    fig.tight_layout()
    fig.savefig(out_file, dpi=100)
    plt.close(fig)
    return out_file


def plot_push(metrics: dict, out: Path) -> Path:
    """Survival and fall-and-recover rates against the impulse."""
    plt = _plt()
    b = metrics["push"]["by_impulse"]
    fig, ax = plt.subplots(figsize=(6, 4))
    if b:
        x = [e["impulse_ns"] for e in b]
        ax.plot(x, [e["survival_rate"] for e in b], "o-", label="no fall")
        ax.plot(x, [e["fall_and_recover_rate"] for e in b], "s--", label="fell, got up")
        ax.legend()
    ax.set_xlabel("impulse on the pelvis (N s)")
    ax.set_ylabel("share of trials")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("pushes while walking 1 m/s")
    fig.tight_layout()
    p = out / "push.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def make_plots(metrics: dict, rollouts: list[Rollout], out: Path) -> list[Path]:
    """All PNGs of one backend's evaluation into ``out``."""
    by = {r.name: r for r in rollouts}
    paths = [plot_tracking(metrics, out), plot_time_to_stand(metrics, out), plot_gait(metrics, by, out),
             plot_gate(metrics, out), plot_push(metrics, out)]
    for pose in ("supine", "prone"):
        r = next((r for n, r in by.items() if n.startswith(f"sequence_{pose}") or n == f"demo_{pose}"), None)
        if r is not None:
            paths.append(plot_timeline(r, out / f"sequence_{pose}.png", criteria(metrics),
                                       f"{r.name}: supine/prone -> stand -> walk 1 m/s -> fast -> run 2.5 m/s -> walk -> stop"))
    return paths


def _ci(x) -> str:
    return "-" if not x else f"[{x[0]:.3f}, {x[1]:.3f}]"


def _rate_ci(s: dict | None, key: str = "success_rate", ci: str = "ci95") -> str:
    """``0.950 [0.888, 0.978]`` of a section with a rate and its interval."""
    if not s:
        return "-"
    return f"{_fmt(s.get(key))} {_ci(s.get(ci))}"


def headline(m: dict) -> dict[str, str]:
    """The figures a reader looks at first, formatted, by label (one condition's sections)."""
    out: dict[str, str] = {}
    ts = m.get("tracking_summary", {})
    for mode in ("normal", "fast"):
        t = ts.get(mode)
        if t:
            w = t["worst_command"] or {}
            out[f"forward {mode}: mean |mean vx - cmd| (m/s)"] = _fmt(t["mean_err_vx_mps"])
            out[f"forward {mode}: worst command, worst trial"] = (f"{_fmt(w.get('err_vx_worst_mps'))} at {w['cmd_vx']:+.1f}"
                                                                  if w else "-")
            out[f"forward {mode}: survived"] = _rate_ci(t["survival"])
    straight = [t for t in m.get("tracking", []) if t["cmd_vy"] == 0.0 and t["cmd_wz"] == 0.0 and t["mode"] == "normal"]
    yaw = [abs(t["yaw_drift_rps"]) for t in straight if t.get("yaw_drift_rps") is not None]
    lat = [abs(t["lateral_drift_mps"]) for t in straight if t.get("lateral_drift_mps") is not None]
    out["straight, normal mode: worst |yaw drift| (rad/s)"] = _fmt(max(yaw)) if yaw else "-"
    out["straight, normal mode: worst |lateral drift| (m/s)"] = _fmt(max(lat)) if lat else "-"
    for t in m.get("tracking", []):
        if t["cmd_wz"] != 0.0 and t["mean_wz_rps"] is not None:
            out[f"turn {t['cmd_wz']:+.1f} rad/s: share reached"] = _fmt(t["mean_wz_rps"] / t["cmd_wz"])
    rec = m.get("recovery", {})
    if "all" in rec:
        out["get up, all starts: success"] = _rate_ci(rec["all"])
        out["get up, all starts: median time (s)"] = _fmt(rec["all"]["median_time_s"])
        g = rec["all"].get("gentleness")
        if g:
            out["get up: peak joint speed, median / max (rad/s)"] = (f"{_fmt(g['peak_joint_speed_rps_median'], 1)} / "
                                                                     f"{_fmt(g['peak_joint_speed_rps_max'], 1)}")
            out["get up: non-foot impacts per trial"] = _fmt(g["impacts_per_trial"], 2)
    out["sequences: success"] = _rate_ci(m.get("sequences"))
    for e in m.get("push", {}).get("by_impulse", []):
        if e["impulse_ns"] == PUSH_IMPULSE_NS:
            out[f"push {PUSH_IMPULSE_NS:g} N s at 1 m/s: no fall"] = _rate_ci(e, "survival_rate", "survival_ci95")
    walk = {j: v["walk_mean"] for j, v in (m.get("load") or {}).items() if v.get("walk_mean") is not None}
    if walk:
        j = max(walk, key=walk.get)
        out["walking: highest mean |tau| / limit"] = f"{_fmt(walk[j])} ({j})"
    for regime, st in m.get("style", {}).items():
        out[f"style {regime}: clip distance (clip vs itself)"] = (f"{_fmt(st.get('clip_distance'))} "
                                                                  f"({_fmt(st.get('clip_self_distance'))})")
    return out


def flatten_for_diff(m: dict) -> dict[str, float | None]:
    """Scalar metrics of a metrics.json by a readable key (for the python-vs-cpp table)."""
    out: dict[str, float | None] = {}
    for t in m.get("tracking", []):
        k = f"tracking err_mps {t['mode']} vx={t['cmd_vx']:+.1f} vy={t['cmd_vy']:+.1f} wz={t['cmd_wz']:+.1f}"
        out.setdefault(k, t["err_mps"])
        out.setdefault(k.replace("err_mps", "survived"), float(t["survived"]))
        out.setdefault(k.replace("err_mps", "fall_time_s"), t.get("fall_time_s"))
    for p, s in m.get("recovery", {}).items():
        for f in ("success_rate", "median_time_s", "p90_time_s", "host_success_rate"):
            out[f"recovery {p} {f}"] = s.get(f)
    out["sequences success_rate"] = m.get("sequences", {}).get("success_rate")
    for e in m.get("push", {}).get("by_impulse", []):
        out[f"push {e['impulse_ns']:.0f} N s survival_rate"] = e["survival_rate"]
    for g in m.get("gait", []):
        if g["stats"]:
            for f in ("double_support_fraction", "flight_fraction", "stride_length_m", "cadence_spm", "foot_slip_mps"):
                out[f"gait vx={g['cmd_vx']:+.1f} {f}"] = g["stats"].get(f)
    out["gate share_rec (over each backend's own trials)"] = m.get("gate", {}).get("share_rec")
    for regime, st in m.get("style", {}).items():
        out[f"style {regime} clip_distance"] = st.get("clip_distance")
    for j, v in m.get("load", {}).items():
        out[f"load {j} walk_mean"] = v.get("walk_mean")
    return out


def diff_table(a: dict, b: dict, name_a: str = "python", name_b: str = "cpp") -> str:
    """Markdown table of every scalar metric of both runs and their difference (b - a)."""
    fa, fb = flatten_for_diff(a), flatten_for_diff(b)
    lines = [f"| metric | {name_a} | {name_b} | {name_b} - {name_a} |", "|---|---|---|---|"]
    for k in list(dict.fromkeys(list(fa) + list(fb))):
        x, y = fa.get(k), fb.get(k)
        d = None if x is None or y is None else y - x
        lines.append(f"| {k} | {_fmt(x)} | {_fmt(y)} | {_fmt(d)} |")
    return "\n".join(lines)


def _tracking_lines(m: dict, cfg: ST.CriteriaCfg) -> list[str]:
    L = ["### Velocity tracking", "",
         f"err: mean body-frame |v_xy - cmd| after a {cfg.settle_s:g} s settle; err vx: |mean vx - cmd vx|; "
         "drift: mean vy / yaw rate where that axis is not commanded; heading: change over the window.", "",
         "| mode | cmd vx | cmd vy | cmd wz | err (m/s) | err vx (m/s) | mean vx | mean vy | mean wz | lat. drift (m/s) "
         "| yaw drift (rad/s) | heading (rad) | survived |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in m["tracking"]:
        L.append(f"| {t['mode']} | {t['cmd_vx']:+.1f} | {t['cmd_vy']:+.1f} | {t['cmd_wz']:+.1f} | {_fmt(t['err_mps'])} | "
                 f"{_fmt(t.get('err_vx_mps'))} | {_fmt(t['mean_vx_mps'])} | {_fmt(t.get('mean_vy_mps'))} | "
                 f"{_fmt(t.get('mean_wz_rps'))} | {_fmt(t.get('lateral_drift_mps'))} | {_fmt(t.get('yaw_drift_rps'))} | "
                 f"{_fmt(t.get('heading_change_rad'))} | {_fmt(t['survived'])} |")
    for mode, t in m.get("tracking_summary", {}).items():
        w = t["worst_command"]
        L += ["", f"{mode}: mean err {_fmt(t['mean_err_mps'])} m/s, mean err vx {_fmt(t['mean_err_vx_mps'])} m/s, worst "
              + (f"{_fmt(w['err_vx_worst_mps'])} m/s at {w['cmd_vx']:+.1f} m/s" if w else "-")
              + f"; survived {_rate_ci(t['survival'])}"]
    return L + [""]


def _recovery_lines(m: dict, cfg: ST.CriteriaCfg) -> list[str]:
    L = ["### Getting up", "", f"Success: {stand_rule(cfg)} (Wilson 95 % interval). HoST: {host_rule(cfg)}. "
         "Peak joint speed and base acceleration up to standing; impacts: non-foot floor contacts above "
         "the threshold of `runner.IMPACT_BODY_WEIGHTS`.", "",
         "| start | trials | success [95 % CI] | median time (s) | p90 time (s) | HoST | peak joint speed med / max (rad/s) "
         "| peak base acc med / max (m/s^2) | impacts / trial |", "|---|---|---|---|---|---|---|---|---|"]
    for p, s in m["recovery"].items():
        g = s.get("gentleness") or {}
        L.append(f"| {p} | {s['trials']} | {_rate_ci(s)} | {_fmt(s['median_time_s'])} | {_fmt(s['p90_time_s'])} | "
                 f"{_fmt(s['host_success_rate'])} | {_fmt(g.get('peak_joint_speed_rps_median'), 1)} / "
                 f"{_fmt(g.get('peak_joint_speed_rps_max'), 1)} | {_fmt(g.get('peak_base_acc_mps2_median'), 1)} / "
                 f"{_fmt(g.get('peak_base_acc_mps2_max'), 1)} | {_fmt(g.get('impacts_per_trial'), 2)} |")
    return L + [""]


def _sequence_push_lines(m: dict, cfg: ST.CriteriaCfg) -> list[str]:
    sq = m["sequences"]
    L = ["### Sequences", "", "lying -> stand -> walk 1 m/s -> fast -> run 2.5 m/s -> walk -> stop; "
         f"success = stood up within {cfg.stand_horizon_s:g} s, no fall after.", "",
         "| start | trials | success [95 % CI] |", "|---|---|---|"]
    for p, s in sq.get("per_start", {}).items():
        L.append(f"| {p} | {s['trials']} | {_rate_ci(s)} |")
    L.append(f"| all | {sq['trials']} | {_rate_ci(sq)} |")
    L += ["", "### Pushes while walking 1 m/s", "", "| impulse (N s) | trials | no fall [95 % CI] | fell and got up |",
          "|---|---|---|---|"]
    for e in m["push"]["by_impulse"]:
        L.append(f"| {e['impulse_ns']:.0f} | {e['trials']} | {_rate_ci(e, 'survival_rate', 'survival_ci95')} | "
                 f"{_fmt(e['fall_and_recover_rate'])} |")
    return L + [""]


def _gait_lines(m: dict) -> list[str]:
    rates = sorted({round(g["stats"]["support_rate_hz"]) for g in m["gait"] if (g["stats"] or {}).get("support_rate_hz")})
    L = ["### Gait (forward tracking windows, surviving trials)", "",
         f"Double support and flight: shares of time at {' / '.join(map(str, rates)) or '-'} Hz (the physics "
         "rate where the backend gives it, else the sample rate; metrics.gait_stats); strides and cadence "
         "from the touchdowns in the policy-rate samples.", "",
         "| cmd vx | double support | flight | stride (m) | cadence (steps/min) | slip (m/s) | asym. duty | asym. step time |",
         "|---|---|---|---|---|---|---|---|"]
    for g in m["gait"]:
        s = g["stats"] or {}
        L.append(f"| {g['cmd_vx']:+.1f} | {_fmt(s.get('double_support_fraction'))} | {_fmt(s.get('flight_fraction'))} | "
                 f"{_fmt(s.get('stride_length_m'))} | {_fmt(s.get('cadence_spm'), 1)} | {_fmt(s.get('foot_slip_mps'))} | "
                 f"{_fmt(s.get('asymmetry_duty'))} | {_fmt(s.get('asymmetry_step_time'))} |")
    g = m["gate"]
    return L + ["", f"Gate: |g_z + 1| over {g['samples']} samples; threshold {g['threshold']}; share of transitions on "
                f"rec {_fmt(g['share_rec'])}, on loco {_fmt(g['share_loco'])}.", ""]


LOAD_ROWS = 10
"""Joints shown in report.md's load table (the highest mean load while walking first)."""


def _load_lines(m: dict) -> list[str]:
    load = m.get("load") or {}
    if not load:
        return []
    cols = [c for c in ("stand", "walk_0p5", "walk_1p0") if f"{c}_mean" in next(iter(load.values()))]
    key = "walk_mean" if "walk_mean" in next(iter(load.values())) else f"{cols[0]}_mean"
    L = ["### Joint load", "", "|tau| / effort limit over the settled windows of the normal-mode tracking trials: "
         "mean, p95 and the share of samples at the limit; every joint is in metrics.json.", "",
         "| joint | " + " | ".join(f"{c} mean / p95 / at limit" for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for j, v in sorted(load.items(), key=lambda kv: -(kv[1][key] or 0.0))[:LOAD_ROWS]:
        L.append(f"| {j} | " + " | ".join(f"{_fmt(v[c + '_mean'])} / {_fmt(v[c + '_p95'])} / {_fmt(v[c + '_at_limit'])}"
                                           for c in cols) + " |")
    return L + [""]


def _style_lines(m: dict) -> list[str]:
    st = m.get("style") or {}
    if not st:
        return []
    L = ["### Style against the clips", "", "clip distance: per-feature Wasserstein-1 between the policy's and the "
         "clip's distributions over the clip's spread, averaged (docs/eval.md); 0 is the clip itself.", ""]
    for regime, s in st.items():
        L.append(f"**{regime}** (clip {s.get('clip')}, {_fmt(s.get('clip_speed_mps'))} m/s; policy at "
                 f"{_fmt(s.get('cmd_vx_mps'))} m/s, {s.get('samples')} samples): distance {_fmt(s.get('clip_distance'))}, "
                 f"clip against itself {_fmt(s.get('clip_self_distance'))}.")
        fig = s.get("figures") or {}
        pol, clip = fig.get("policy") or {}, fig.get("clip") or {}
        keys = [k for k in clip if isinstance(clip.get(k), (int, float)) and not isinstance(clip.get(k), bool)]
        if keys:
            L += ["", "| figure | policy | clip |", "|---|---|---|"]
            L += [f"| {k} | {_fmt(pol.get(k))} | {_fmt(clip.get(k))} |" for k in keys]
        worst = s.get("worst_features") or []
        if worst:
            L.append("")
            L.append("worst features: " + ", ".join(f"{w['name']} {_fmt(w['distance'], 2)}" for w in worst))
        L.append("")
    return L


def condition_lines(m: dict, cfg: ST.CriteriaCfg) -> list[str]:
    """Every section of one condition's results, as report.md lines."""
    return (_tracking_lines(m, cfg) + _recovery_lines(m, cfg) + _sequence_push_lines(m, cfg) + _gait_lines(m)
            + _load_lines(m) + _style_lines(m))


def conditions_of(metrics: dict) -> dict[str, dict]:
    """{condition: its sections}: the first condition's are metrics.json's top level."""
    names = metrics.get("conditions") or ["nominal"]
    return {n: (metrics if i == 0 else metrics[n]) for i, n in enumerate(names)}


def write_report(out: Path, metrics: dict, plots: list[Path], compare: dict | None = None) -> Path:
    """report.md: the headline figures of every condition side by side, each condition's tables,
    links to the plots, and the python-vs-cpp table of each condition when ``compare`` (the other
    backend's metrics) is given."""
    b = metrics["bundle"]
    cfg = criteria(metrics)
    conds = conditions_of(metrics)
    L = [f"# Evaluation of `{b['name']}`", "",
         f"bundle `{b['path']}` (source: {b['source']}, onnx sha256 {b['onnx_sha256'][:12]}...), "
         f"backend `{metrics['backend']}`, suite `{metrics['suite']}`, seed {metrics['seed']} "
         f"(seed set: **{metrics.get('seed_set') or 'none: not a dev or release seed'}**), "
         f"conditions: {', '.join(conds)}", ""]
    if metrics.get("bank"):
        L += [f"Start poses: the held-out bank of seed {metrics['seed']}, {metrics['bank']['poses']} poses in "
              f"{len(metrics['bank']['families'])} families ({', '.join(metrics['bank']['families'])}).", ""]
    if "randomized" in conds:
        L += ["Randomized ranges (per trial): " + ", ".join(f"{k} {v}" for k, v in metrics["conditions_ranges"].items()), ""]
    if metrics.get("notes"):
        L += ["Notes:", ""] + [f"- {n}" for n in metrics["notes"]] + [""]
    heads = {c: headline(m) for c, m in conds.items()}
    labels = list(dict.fromkeys(k for h in heads.values() for k in h))
    L += ["## Headline", "", "| | " + " | ".join(conds) + " |", "|---" * (len(conds) + 1) + "|"]
    L += [f"| {k} | " + " | ".join(heads[c].get(k, "-") for c in conds) + " |" for k in labels] + [""]
    for c, m in conds.items():
        L += [f"## Condition: {c}", ""] + condition_lines(m, cfg)
    if compare is not None:
        other = conditions_of(compare)
        for c, m in conds.items():
            if c in other:
                a, bb = (other[c], m) if metrics["backend"] == "cpp" else (m, other[c])
                L += [f"## Python versus C++ (sim-to-sim), {c}", "", diff_table(a, bb), ""]
    L += ["## Plots", "", f"Of the {next(iter(conds))} condition.", ""] + [f"![{p.stem}]({p.name})" for p in plots] + [""]
    path = out / "report.md"
    path.write_text("\n".join(L))
    return path
