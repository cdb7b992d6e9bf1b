"""Runs a suite on a backend and turns the rollouts into the metrics.json dictionary."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from sdamp.eval import metrics as M
from sdamp.eval.rollout import Rollout
from sdamp.eval.suites import START_POSES, Scenario
from sdamp.robot import standing as ST


def derived(r: Rollout, cfg: ST.CriteriaCfg) -> dict:
    """Per-sample signals of a rollout: height (m), tilt (rad), gate |g_z + 1|, fallen, v_b (m/s)."""
    g = M.projected_gravity(r.base_quat_wxyz)
    gate = M.gate_signal(g[:, 2])
    h = r.base_pos_w[:, 2]
    return {"height": h, "tilt": np.arccos(np.clip(-g[:, 2], -1.0, 1.0)), "gate": gate,
            "fallen": ST.fallen_mask(h, gate, cfg), "vel_b": M.quat_rotate_inverse(r.base_quat_wxyz, r.base_lin_vel_w)}


def _round_none(x):
    return None if x is None else float(x)


def trial_metrics(s: Scenario, r: Rollout, cfg: ST.CriteriaCfg) -> dict:
    """The per-trial results of one scenario (kind-specific), JSON-ready."""
    d = derived(r, cfg)
    out: dict = {"name": s.name, "kind": s.kind, "start": s.start}
    if s.kind == "tracking":
        w = s.windows[0]
        e = M.window_tracking_error(r.t_s, d["vel_b"], r.base_ang_vel_b, np.asarray(w.target), w.t0_s, w.t1_s, cfg.settle_s)
        fall = M.first_fall_time(r.t_s, d["fallen"])
        out.update({"cmd_vx": float(w.target[0]), "cmd_vy": float(w.target[1]), "cmd_wz": float(w.target[2]),
                    "mode": w.mode, "err_mps": e["err_mps"], "err_wz_rps": e["err_wz_rps"],
                    "mean_vx_mps": e["mean_vx_mps"], "mean_vy_mps": e["mean_vy_mps"], "mean_wz_rps": e["mean_wz_rps"],
                    "survived": fall is None, "fall_time_s": fall})
        sl = r.slice(w.t0_s + cfg.settle_s, w.t1_s)
        out["gait"] = M.gait_stats(sl.t_s, sl.foot_contact, sl.foot_pos_w, support_substeps=sl.support_substeps) if fall is None else None
    elif s.kind == "recovery":
        out["time_to_stand_s"] = ST.time_to_stand(r.t_s, d["height"], d["tilt"], cfg)
        out["host_success"] = ST.host_success(d["height"][r.t_s <= cfg.stand_horizon_s + 1e-9], cfg)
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


def aggregate(scenarios: list[Scenario], rollouts: list[Rollout], cfg: ST.CriteriaCfg) -> dict:
    """metrics.json's result sections from all trials: tracking, recovery, sequences, push,
    gait, gate, plus ``trials`` (every per-trial record)."""
    trials = [trial_metrics(s, r, cfg) for s, r in zip(scenarios, rollouts)]
    tracking = [{k: t[k] for k in ("cmd_vx", "cmd_vy", "cmd_wz", "mode", "err_mps", "err_wz_rps", "mean_vx_mps",
                                   "mean_vy_mps", "mean_wz_rps", "survived", "fall_time_s")}
                for t in trials if t["kind"] == "tracking"]
    rec_by = defaultdict(list)
    for t in trials:
        if t["kind"] == "recovery":
            rec_by[t["start"]].append(t)
    recovery = {}
    for pose in START_POSES:
        ts = rec_by.get(pose, [])
        if not ts:
            continue
        s = M.summarize_times([t["time_to_stand_s"] for t in ts])
        s["host_success_rate"] = float(np.mean([t["host_success"] for t in ts]))
        s["times_s"] = [t["time_to_stand_s"] for t in ts]
        recovery[pose] = s
    seq = [t for t in trials if t["kind"] == "sequence"]
    sequences = {"trials": len(seq), "success_rate": float(np.mean([t["success"] for t in seq])) if seq else None,
                 "per_start": {}}
    for pose in ("supine", "prone"):
        ps = [t for t in seq if t["start"] == pose]
        if ps:
            sequences["per_start"][pose] = {"trials": len(ps), "success_rate": float(np.mean([t["success"] for t in ps]))}
    pushes = [t for t in trials if t["kind"] == "push"]
    by_mag = defaultdict(list)
    for t in pushes:
        by_mag[t["impulse_ns"]].append(t)
    push = {
        "trials": [{k: t[k] for k in ("impulse_ns", "direction_deg", "walking_before_push", "fell", "recovered", "time_to_stand_s")}
                   for t in pushes],
        "by_impulse": [{"impulse_ns": m, "trials": len(v),
                        "survival_rate": float(np.mean([not t["fell"] for t in v])),
                        "fall_and_recover_rate": float(np.mean([bool(t["fell"] and t["recovered"]) for t in v]))}
                       for m, v in sorted(by_mag.items())],
    }
    gait = []
    for t in trials:
        if t["kind"] == "tracking" and t["cmd_vy"] == 0.0 and t["cmd_wz"] == 0.0:
            g = dict(t["gait"]) if t["gait"] is not None else None
            gait.append({"cmd_vx": t["cmd_vx"], "mode": t["mode"], "survived": t["survived"], "stats": g})
    gate = M.gate_stats([derived(r, cfg)["gate"] for r in rollouts], cfg.gate_threshold)
    return {"tracking": tracking, "recovery": recovery, "sequences": sequences, "push": push,
            "gait": gait, "gate": gate, "trials": trials}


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


def evaluate_backend(backend, bundle_dir, bundle: dict, suite: str, seed: int, out, kinds=None,
                     progress: bool = True, cfg: ST.CriteriaCfg = ST.CriteriaCfg(), compare: dict | None = None,
                     scenarios: list[Scenario] | None = None) -> dict:
    """Runs ``suite`` on ``backend`` and writes metrics.json, report.md, rollouts.npz and the
    plots into ``out``. Returns the metrics.

    Args:
        backend: a PythonBackend or CppBackend (anything with ``name`` and ``run(scenario)``).
        kinds: restrict to these scenario kinds (tracking, recovery, sequence, push); None = all.
        compare: the other backend's metrics, for report.md's difference table.
        scenarios: run these instead of the suite's (tests; ``suite`` is then only a label).
    """
    from pathlib import Path

    from sdamp.eval import report
    from sdamp.eval.suites import build_suite
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if scenarios is None:
        scenarios = build_suite(suite, seed, bundle["commands"]["normal"], bundle["commands"]["fast"])
    notes = []
    if kinds:
        scenarios = [s for s in scenarios if s.kind in kinds]
    rollouts = run_suite(backend, scenarios, progress=progress, desc=f"{backend.name} {suite}")
    m = aggregate(scenarios, rollouts, cfg)
    result = {"bundle": bundle_info(bundle_dir, bundle), "backend": backend.name, "suite": suite, "seed": int(seed),
              "criteria": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}, **m, "notes": notes}
    if getattr(backend, "sim_dt_s", None) is not None:
        result["notes"].append(f"g1_sim ran with --dt {backend.sim_dt_s!r} s, not its default")
    if getattr(backend, "retries", 0):
        result["notes"].append(f"{backend.retries} trial(s) re-run after a stale-state fault of g1_fsm")
    report.write_metrics(out / "metrics.json", result)
    report.save_rollouts(out / "rollouts.npz", rollouts)
    plots = report.make_plots(result, rollouts, out)
    report.write_report(out, result, plots, compare)
    return result
