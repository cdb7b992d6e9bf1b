"""Runs a suite on a backend and turns the rollouts into the metrics.json dictionary."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from sdamp.eval import metrics as M
from sdamp.eval.rollout import Rollout
from sdamp.eval.suites import Scenario
from sdamp.robot import g1
from sdamp.robot import standing as ST


def derived(r: Rollout, cfg: ST.CriteriaCfg) -> dict:
    """Per-sample signals of a rollout: height (m), tilt (rad), gate |g_z + 1|, fallen, v_b (m/s)."""
    g = M.projected_gravity(r.base_quat_wxyz)
    gate = M.gate_signal(g[:, 2])
    h = r.base_pos_w[:, 2]
    return {"height": h, "tilt": ST.tilt_of_gravity_z(g[:, 2]), "gate": gate,
            "fallen": ST.fallen_mask(h, gate, cfg), "vel_b": M.quat_rotate_inverse(r.base_quat_wxyz, r.base_lin_vel_w)}


IMPACT_BODY_WEIGHTS = 2.0
"""An impact: a floor contact on a body other than the feet pushing with more than this many
times the robot's weight (lying still presses with a fraction of it, so resting is not counted)."""
LOAD_REGIMES = {"stand": 0.0, "walk_0p5": 0.5, "walk_1p0": 1.0}
"""The joint-load regimes: forward tracking trials in normal mode at these commands (m/s)."""


def _family(s: Scenario) -> str:
    return s.pose.family if s.pose is not None else s.start


def trial_metrics(s: Scenario, r: Rollout, cfg: ST.CriteriaCfg, weight_n: float | None = None) -> dict:
    """The per-trial results of one scenario (kind-specific), JSON-ready.

    ``weight_n``: the robot's weight, N, for the get-up's impact count (None: no gentleness)."""
    d = derived(r, cfg)
    out: dict = {"name": s.name, "kind": s.kind, "start": _family(s), "condition": s.plant.name}
    if s.kind == "tracking":
        w = s.windows[0]
        target = np.asarray(w.target)
        e = M.window_tracking_error(r.t_s, d["vel_b"], r.base_ang_vel_b, target, w.t0_s, w.t1_s, cfg.settle_s)
        fall = M.first_fall_time(r.t_s, d["fallen"])
        out.update({"cmd_vx": float(w.target[0]), "cmd_vy": float(w.target[1]), "cmd_wz": float(w.target[2]),
                    "mode": w.mode, "err_mps": e["err_mps"], "err_wz_rps": e["err_wz_rps"],
                    "mean_vx_mps": e["mean_vx_mps"], "mean_vy_mps": e["mean_vy_mps"], "mean_wz_rps": e["mean_wz_rps"],
                    **M.window_drift(r.t_s, d["vel_b"], r.base_ang_vel_b, r.base_quat_wxyz, target, w.t0_s, w.t1_s,
                                     cfg.settle_s),
                    "survived": fall is None, "fall_time_s": fall})
        sl = r.slice(w.t0_s + cfg.settle_s, w.t1_s)
        out["gait"] = M.gait_stats(sl.t_s, sl.foot_contact, sl.foot_pos_w, support_substeps=sl.support_substeps) if fall is None else None
    elif s.kind == "recovery":
        out["time_to_stand_s"] = ST.time_to_stand(r.t_s, d["height"], d["tilt"], cfg)
        out["host_success"] = ST.host_success(d["height"][r.t_s <= cfg.stand_horizon_s + 1e-9], cfg)
        if weight_n is not None and r.joint_vel is not None and r.nonfoot_force_max_n is not None:
            t_end = None if out["time_to_stand_s"] is None else out["time_to_stand_s"] + cfg.stand_hold_s
            out["gentleness"] = M.gentleness(r.t_s, r.joint_vel, r.base_lin_vel_w, r.nonfoot_force_max_n,
                                             IMPACT_BODY_WEIGHTS * weight_n, t_end)
    elif s.kind in ("sequence", "demo"):
        tts = ST.time_to_stand(r.t_s, d["height"], d["tilt"], cfg)
        fall = None if tts is None else M.first_fall_time(r.t_s, d["fallen"], after_s=tts)
        out.update({"time_to_stand_s": tts, "fall_time_s": fall, "success": tts is not None and fall is None})
        out["max_speed_mps"] = float(np.max(d["vel_b"][:, 0])) if len(r.t_s) else None
    elif s.kind == "push":
        p = s.pushes[0]
        before = M.first_fall_time(r.t_s[r.t_s < p.t_s], d["fallen"][r.t_s < p.t_s])
        fall = M.first_fall_time(r.t_s, d["fallen"], after_s=p.t_s)
        rec = None
        if fall is not None:
            rec = ST.time_to_stand(r.t_s, d["height"], d["tilt"], cfg, start_s=fall)
        out.update({"impulse_ns": float(np.linalg.norm(p.impulse_w)),
                    "direction_deg": float(math.degrees(math.atan2(p.impulse_w[1], p.impulse_w[0]))),
                    "walking_before_push": before is None, "fell": fall is not None,
                    "recovered": None if fall is None else rec is not None,
                    "time_to_stand_s": rec})
    return out


def _rate(flags: list[bool]) -> dict:
    """{trials, successes, success_rate, ci95} of a list of outcomes."""
    n, k = len(flags), int(sum(bool(f) for f in flags))
    return {"trials": n, "successes": k, "success_rate": k / n if n else None, "ci95": M.wilson_ci95(k, n)}


TRACKING_KEYS = ("cmd_vx", "cmd_vy", "cmd_wz", "mode", "err_mps", "err_wz_rps", "mean_vx_mps", "mean_vy_mps",
                 "mean_wz_rps", "err_vx_mps", "lateral_drift_mps", "yaw_drift_rps", "heading_change_rad", "survived",
                 "fall_time_s")


def _tracking_summary(tracking: list[dict]) -> dict:
    """Per mode, over the forward commands: mean and worst |mean vx - cmd| (repeats pooled by
    command: the worst trial of a command counts), and the survival rate with its interval."""
    out = {}
    for mode in ("normal", "fast"):
        fwd = [t for t in tracking if t["mode"] == mode and t["cmd_vy"] == 0.0 and t["cmd_wz"] == 0.0]
        if not fwd:
            continue
        by_cmd = defaultdict(list)
        for t in fwd:
            by_cmd[t["cmd_vx"]].append(t)
        per_cmd = []
        for vx, ts in sorted(by_cmd.items()):
            errs = [t["err_vx_mps"] for t in ts if t["err_vx_mps"] is not None]
            per_cmd.append({"cmd_vx": vx, "trials": len(ts), "err_vx_mean_mps": float(np.mean(errs)) if errs else None,
                            "err_vx_worst_mps": float(max(errs)) if errs else None})
        have = [c for c in per_cmd if c["err_vx_worst_mps"] is not None]
        worst = max(have, key=lambda c: c["err_vx_worst_mps"]) if have else None
        errs = [t["err_mps"] for t in fwd if t["err_mps"] is not None]
        out[mode] = {"per_command": per_cmd, "mean_err_mps": float(np.mean(errs)) if errs else None,
                     "mean_err_vx_mps": float(np.mean([c["err_vx_mean_mps"] for c in have])) if have else None,
                     "worst_command": worst, "survival": _rate([t["survived"] for t in fwd])}
    return out


def _recovery(trials: list[dict]) -> dict:
    """Per start family and ``all``: success rate with its Wilson interval, time statistics,
    HoST's rate and the get-up's gentleness (medians and maxima over the trials)."""
    by = defaultdict(list)
    for t in trials:
        if t["kind"] == "recovery":
            by[t["start"]].append(t)
    if by:
        by["all"] = [t for ts in by.values() for t in ts]
    out = {}
    for fam, ts in by.items():
        s = M.summarize_times([t["time_to_stand_s"] for t in ts])
        s.update({k: v for k, v in _rate([t["time_to_stand_s"] is not None for t in ts]).items() if k != "trials"})
        s["host_success_rate"] = float(np.mean([t["host_success"] for t in ts]))
        s["times_s"] = [t["time_to_stand_s"] for t in ts]
        g = [t["gentleness"] for t in ts if t.get("gentleness") and t["gentleness"]["peak_joint_speed_rps"] is not None]
        if g:
            s["gentleness"] = {
                "peak_joint_speed_rps_median": float(np.median([x["peak_joint_speed_rps"] for x in g])),
                "peak_joint_speed_rps_max": float(max(x["peak_joint_speed_rps"] for x in g)),
                "peak_base_acc_mps2_median": float(np.median([x["peak_base_acc_mps2"] for x in g])),
                "peak_base_acc_mps2_max": float(max(x["peak_base_acc_mps2"] for x in g)),
                "impacts_per_trial": float(np.mean([x["impacts"] for x in g])),
                "peak_nonfoot_force_n_median": float(np.median([x["peak_nonfoot_force_n"] for x in g]))}
        out[fam] = s
    return out


def _load(scenarios: list[Scenario], rollouts: list[Rollout], cfg: ST.CriteriaCfg) -> dict:
    """Joint load per joint (``g1.JOINT_NAMES``) in the regimes of LOAD_REGIMES, over the settled
    window of each surviving trial: mean and p95 of |tau| / limit and the share at the limit
    (the limit the plant clamped at: effort limit x motor strength); ``walk_*`` pools the walks."""
    pooled: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    for s, r in zip(scenarios, rollouts):
        if s.kind != "tracking" or r.joint_tau is None or s.windows[0].mode != "normal":
            continue
        w = s.windows[0]
        regime = next((k for k, vx in LOAD_REGIMES.items() if w.target == (vx, 0.0, 0.0)), None)
        if regime is None or M.first_fall_time(r.t_s, derived(r, cfg)["fallen"]) is not None:
            continue
        m = (r.t_s >= w.t0_s + cfg.settle_s - 1e-9) & (r.t_s < w.t1_s - 1e-9)
        part = (r.joint_tau[m], np.asarray(g1.EFFORT_LIMIT, dtype=np.float64) * s.plant.motor_strength)
        pooled[regime].append(part)
        if regime.startswith("walk"):
            pooled["walk"].append(part)
    if not pooled:
        return {}
    stats = {}
    for regime, parts in pooled.items():
        ratio = np.concatenate([np.abs(tau) / lim for tau, lim in parts])
        stats[regime] = M.load_stats(ratio, np.ones(ratio.shape[1]))
    out = {}
    for j, name in enumerate(g1.JOINT_NAMES):
        out[name] = {f"{regime}_{k}": v[k][j] for regime, v in stats.items() for k in ("mean", "p95", "at_limit")}
    return out


def _sequences(trials: list[dict]) -> dict:
    seq = [t for t in trials if t["kind"] == "sequence"]
    out = _rate([t["success"] for t in seq])
    out["per_start"] = {}
    for fam in sorted({t["start"] for t in seq}):
        out["per_start"][fam] = _rate([t["success"] for t in seq if t["start"] == fam])
    return out


def _push(trials: list[dict]) -> dict:
    pushes = [t for t in trials if t["kind"] == "push"]
    by_mag = defaultdict(list)
    for t in pushes:
        by_mag[t["impulse_ns"]].append(t)
    by_impulse = []
    for mag, v in sorted(by_mag.items()):
        surv = _rate([not t["fell"] for t in v])
        by_impulse.append({"impulse_ns": mag, "trials": len(v), "survival_rate": surv["success_rate"],
                           "survival_ci95": surv["ci95"],
                           "fall_and_recover_rate": float(np.mean([bool(t["fell"] and t["recovered"]) for t in v]))})
    return {"trials": [{k: t[k] for k in ("impulse_ns", "direction_deg", "walking_before_push", "fell", "recovered",
                                         "time_to_stand_s")} for t in pushes],
            "by_impulse": by_impulse}


def aggregate(scenarios: list[Scenario], rollouts: list[Rollout], cfg: ST.CriteriaCfg,
              weight_n: float | None = None) -> dict:
    """metrics.json's result sections of one condition from its trials: tracking (+ its summary),
    recovery, sequences, push, gait, gate, load, plus ``trials`` (every per-trial record)."""
    trials = [trial_metrics(s, r, cfg, weight_n) for s, r in zip(scenarios, rollouts)]
    tracking = [{k: t[k] for k in TRACKING_KEYS} for t in trials if t["kind"] == "tracking"]
    gait = []
    for t in trials:
        if t["kind"] == "tracking" and t["cmd_vy"] == 0.0 and t["cmd_wz"] == 0.0:
            g = dict(t["gait"]) if t["gait"] is not None else None
            gait.append({"cmd_vx": t["cmd_vx"], "mode": t["mode"], "survived": t["survived"], "stats": g})
    gate = M.gate_stats([derived(r, cfg)["gate"] for r in rollouts], cfg.gate_threshold)
    return {"tracking": tracking, "tracking_summary": _tracking_summary(tracking), "recovery": _recovery(trials),
            "sequences": _sequences(trials), "push": _push(trials), "gait": gait, "gate": gate,
            "load": _load(scenarios, rollouts, cfg), "trials": trials}


def run_suite(backend, scenarios: list[Scenario], progress: bool = True, desc: str = "") -> list[Rollout]:
    """Runs every scenario on ``backend`` in order, with a tqdm progress bar."""
    from tqdm import tqdm
    out = []
    bar = tqdm(scenarios, desc=desc or backend.name, unit="trial", disable=None if progress else True, dynamic_ncols=True)
    for s in bar:
        bar.set_postfix_str(s.name, refresh=False)
        out.append(backend.run(s))
    return out


def bundle_info(bundle_dir, bundle: dict) -> dict:
    """metrics.json's ``bundle``: where it is and what it is."""
    return {"path": str(bundle_dir), "name": bundle.get("name"), "onnx_sha256": bundle["onnx"]["sha256"],
            "source": bundle.get("provenance", {}).get("source")}


def run_condition(backend, scenarios: list[Scenario], cfg: ST.CriteriaCfg, weight_n: float, refs,
                  progress: bool, desc: str) -> tuple[dict, list[Rollout]]:
    """One condition's trials on ``backend``: (its metrics.json sections, its rollouts). The
    style section is scored against ``refs`` (``style.clip_references()``; None: no style)."""
    from sdamp.eval import style
    rollouts = run_suite(backend, scenarios, progress=progress, desc=desc)
    sections = aggregate(scenarios, rollouts, cfg, weight_n)
    if refs is not None:
        sections["style"] = style.style_section(style.style_trials(scenarios, rollouts, refs, cfg), refs, cfg)
    return sections, rollouts


def evaluate_backend(backend, bundle_dir, bundle: dict, suite: str, seed: int, out, kinds=None,
                     progress: bool = True, cfg: ST.CriteriaCfg = ST.CriteriaCfg(), compare: dict | None = None,
                     scenarios: list[Scenario] | None = None, conditions: tuple[str, ...] = ("nominal",),
                     bank=None, bank_seed: int | None = None, style: bool = True) -> dict:
    """Runs ``suite`` on ``backend`` under each of ``conditions`` and writes metrics.json,
    report.md, the rollouts and the plots into ``out``. Returns the metrics.

    metrics.json's result sections are the first condition's at the top level, and each further
    condition's under its name (``metrics["randomized"]["recovery"]...``).

    Args:
        backend: a PythonBackend or CppBackend (anything with ``name`` and ``run(scenario)``).
        kinds: restrict to these scenario kinds (tracking, recovery, sequence, push); None = all.
        compare: the other backend's metrics, for report.md's difference table.
        scenarios: run these instead of the suite's (tests; ``suite`` is then only a label and
            ``conditions`` must be one).
        conditions: plant conditions (``sdamp.eval.conditions.CONDITIONS``), in order.
        bank: start poses of the recovery trials and sequences (``sdamp.eval.posebank``); None:
            the fixed start poses. ``bank_seed``: the seed it was drawn from (for the record).
        style: score the style section against the clips (needs the motion clips).
    """
    from pathlib import Path

    import mujoco

    from sdamp import ASSETS_DIR
    from sdamp.eval import conditions as C
    from sdamp.eval import report
    from sdamp.eval import style as style_mod
    from sdamp.eval.suites import build_suite
    from sdamp.robot.seeds import seed_set

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "scene.xml"))
    weight_n = float(model.body_mass.sum() * -model.opt.gravity[2])
    refs = style_mod.clip_references(cfg=cfg) if style else None
    result = {"bundle": bundle_info(bundle_dir, bundle), "backend": backend.name, "suite": suite, "seed": int(seed),
              "seed_set": seed_set(int(seed)), "criteria": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
              "conditions": list(conditions), "conditions_ranges": C.ranges(),
              "bank": None if bank is None else {"seed": bank_seed, "poses": len(bank),
                                                 "families": sorted({p.family for p in bank})},
              "notes": []}
    first_rollouts = None
    for k, condition in enumerate(conditions):
        sc = scenarios if scenarios is not None else build_suite(
            suite, seed, bundle["commands"]["normal"], bundle["commands"]["fast"], condition, bank, model.nbody)
        if kinds:
            sc = [s for s in sc if s.kind in kinds]
        sections, rollouts = run_condition(backend, sc, cfg, weight_n, refs, progress, f"{backend.name} {suite} {condition}")
        report.save_rollouts(out / ("rollouts.npz" if k == 0 else f"rollouts_{condition}.npz"), rollouts)
        if k == 0:
            result.update(sections)
            first_rollouts = rollouts
        else:
            result[condition] = sections
    if getattr(backend, "sim_dt_s", None) is not None:
        result["notes"].append(f"g1_sim ran with --dt {backend.sim_dt_s!r} s, not its default")
    if getattr(backend, "retries", 0):
        reruns = getattr(backend, "reruns", [])
        which = "; ".join(f"{r['trial']} attempt {r['attempt']} ({r['phase']}"
                          + (f" at t = {r['t_s']:.2f} s" if r.get("t_s") is not None else "")
                          + f": {'|'.join(r['faults']) or '?'})" for r in reruns)
        result["notes"].append(f"{backend.retries} trial(s) re-run after a fault of g1_fsm: {which}")
        result["reruns"] = reruns
    report.write_metrics(out / "metrics.json", result)
    plots = report.make_plots(result, first_rollouts, out)
    report.write_report(out, result, plots, compare)
    return result
