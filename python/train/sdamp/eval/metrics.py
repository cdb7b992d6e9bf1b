"""Evaluation metrics as pure functions of sampled trajectories (numpy in, floats out).

Conventions: time ``t_s`` in seconds, uniformly sampled (the policy rate); heights are pelvis
heights above the floor (world z, m); quaternions are w, x, y, z, body to world. Results that
cannot be computed (no successful trial, fewer than two touchdowns) are ``None``, never NaN, so
``json.dump`` writes valid JSON.
"""

from __future__ import annotations

import math
import numpy as np

from sdamp.motions import quat as _quat
from sdamp.robot import gate as _gate
from sdamp.robot.standing import tilt_of_gravity_z


def quat_rotate_inverse(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)^T v: a world-frame vector expressed in the body frame (``sdamp.motions.quat``, float64).

    Args:
        quat_wxyz: body-to-world unit quaternions. Shape: (T, 4).
        v: world-frame vectors. Shape: (T, 3) or (3,) (broadcast).

    Returns:
        Body-frame vectors. Shape: (T, 3).
    """
    return _quat.quat_rotate_inverse(np.asarray(quat_wxyz, dtype=np.float64), np.asarray(v, dtype=np.float64))


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity in the body frame, R^T [0, 0, -1] (the observation term). Shape: (T, 3)."""
    return _quat.projected_gravity(np.asarray(quat_wxyz, dtype=np.float64))


def tilt_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and the world z axis, rad, in [0, pi]. Shape: (T,)."""
    return tilt_of_gravity_z(projected_gravity(quat_wxyz)[:, 2])


def gate_signal(gravity_z: np.ndarray) -> np.ndarray:
    """|g_z + 1| (the paper's gate input, ``sdamp.robot.gate.gate_signal``) as float64. Shape: (T,)."""
    return _gate.gate_signal(np.asarray(gravity_z, dtype=np.float64))


def first_fall_time(t_s: np.ndarray, fallen: np.ndarray, after_s: float = -math.inf) -> float | None:
    """Time of the first fallen sample at or after ``after_s``, s; None if it never falls."""
    idx = np.flatnonzero(np.asarray(fallen) & (np.asarray(t_s) >= after_s))
    return float(t_s[idx[0]]) if idx.size else None


def window_tracking_error(t_s: np.ndarray, vel_b: np.ndarray, ang_vel_b: np.ndarray, target: np.ndarray,
                          t0_s: float, t1_s: float, settle_s: float) -> dict:
    """Velocity tracking error of one command window, averaged after the settle time.

    err_mps = mean over samples t0 + settle <= t < t1 of || v_b,xy - (vx, vy)_cmd ||;
    err_wz_rps = mean of | w_b,z - wz_cmd |; mean_vx_mps, mean_vy_mps, mean_wz_rps = means of
    v_b,x, v_b,y and w_b,z (what the robot did on average: the errors also count the gait's own
    sway, the means show a bias, e.g. a robot that does not turn at a turn command).

    Args:
        t_s: times, s. Shape: (T,).
        vel_b: pelvis linear velocity in the body frame, m/s. Shape: (T, 3).
        ang_vel_b: pelvis angular velocity in the body frame, rad/s. Shape: (T, 3).
        target: commanded (vx, vy, wz) of the window. Shape: (3,).
        t0_s, t1_s: window bounds, s.
        settle_s: excluded start of the window, s.

    Returns:
        {err_mps, err_wz_rps, mean_vx_mps, mean_vy_mps, mean_wz_rps, samples}; all but samples
        are None for an empty window.
    """
    m = (t_s >= t0_s + settle_s - 1e-9) & (t_s < t1_s - 1e-9)
    if not m.any():
        return {"err_mps": None, "err_wz_rps": None, "mean_vx_mps": None, "mean_vy_mps": None, "mean_wz_rps": None,
                "samples": 0}
    target = np.asarray(target, dtype=np.float64)
    e_xy = np.linalg.norm(vel_b[m, :2] - target[:2], axis=1)
    e_wz = np.abs(ang_vel_b[m, 2] - target[2])
    return {"err_mps": float(e_xy.mean()), "err_wz_rps": float(e_wz.mean()),
            "mean_vx_mps": float(vel_b[m, 0].mean()), "mean_vy_mps": float(vel_b[m, 1].mean()),
            "mean_wz_rps": float(ang_vel_b[m, 2].mean()), "samples": int(m.sum())}


def summarize_times(times: list[float | None]) -> dict:
    """success_rate, median_time_s, p90_time_s over trials (None = failed trial).

    The time statistics are over the successful trials (numpy's linear-interpolation
    percentile); None when no trial succeeded.
    """
    ok = np.array([x for x in times if x is not None], dtype=np.float64)
    n = len(times)
    return {
        "trials": n,
        "success_rate": float(ok.size / n) if n else None,
        "median_time_s": float(np.median(ok)) if ok.size else None,
        "p90_time_s": float(np.percentile(ok, 90)) if ok.size else None,
    }


MIN_AIR_S = 0.08
"""A touchdown counts as a step only after this long off the ground (from the foot's last contact
sample to the touchdown sample). Decision: at 50 Hz a stance foot running 3 m/s can lose
contact for one or two samples (a rising edge 0.04 or 0.06 s after the last contact), and each
gap would split a stance into two "strides" (a cadence of 343 steps/min where the 0.55 s clock
steps 218); a real swing lasts far longer (0.3 s and more at every speed the policy is
commanded), so 0.08 s rejects the gaps and keeps every step. The support and flight fractions
are counted without this filter (``gait_stats``)."""


def touchdowns(contact: np.ndarray, t_s: np.ndarray | None = None, min_air_s: float = 0.0) -> np.ndarray:
    """Indices k >= 1 where a contact signal rises (False at k - 1, True at k) after at least
    ``min_air_s`` off the ground: t_s[k] - t_s[j] >= min_air_s, j the last contact sample before
    k (a rise with no contact before it in the window always counts). Shape: (T,) -> (K,)."""
    c = np.asarray(contact, dtype=bool)
    rises = np.flatnonzero(c[1:] & ~c[:-1]) + 1
    if min_air_s <= 0.0 or rises.size == 0:
        return rises
    if t_s is None:
        raise ValueError("touchdowns: min_air_s > 0 needs the sample times t_s")
    t = np.asarray(t_s, dtype=np.float64)
    last_on = np.maximum.accumulate(np.where(c, np.arange(c.size), -1))  # last contact index at or before k
    before = last_on[rises - 1]
    return rises[(before < 0) | (t[rises] - t[np.maximum(before, 0)] >= min_air_s - 1e-9)]


def _asym(a: float | None, b: float | None) -> float | None:
    """|a - b| / mean(a, b), the usual symmetry index; None if undefined."""
    if a is None or b is None or a + b == 0.0:
        return None
    return float(abs(a - b) / (0.5 * (a + b)))


def gait_stats(t_s: np.ndarray, contact: np.ndarray, foot_pos_w: np.ndarray, min_air_s: float = MIN_AIR_S,
               support_substeps: np.ndarray | None = None) -> dict:
    """Gait figures of one steady window from foot contacts and foot positions.

    double_support_fraction, single_support_fraction, flight_fraction: shares of time with both,
    one, no foot in contact, at the physics rate when ``support_substeps`` is given (its steps
    over the window's rows; support_rate_hz says the rate), else shares of samples
    (support_rate_hz = the sample rate). Decision: the physics rate, because a double support
    lasts one to three 50 Hz samples at 1 m/s and a gait locked to the control period is sampled
    at the same instants of every step: a policy walking at 1 m/s read 9.7 % double support at
    50 Hz and 7.4 % at its 200 Hz physics rate, in the same window
    (policies/g1_unified/training_log.md). The duty factors behind asymmetry_duty come from the
    same counts.

    Per foot, a stride spans two consecutive touchdowns (rises after at least ``min_air_s`` in
    the air, ``touchdowns``, in the samples):
    stride_time_s, stride_length_m (horizontal distance of the foot between the touchdowns),
    averaged over both feet; cadence_spm = 2 * 60 / stride_time_s (steps per minute).
    foot_slip_mps: mean horizontal foot speed (finite difference) over sample pairs with the foot
    in contact at both ends. Asymmetry (|L - R| / mean): of the duty factor (contact share), of
    the stride length, and of the step times (left touchdown to the next right one versus right
    to the next left).

    Args:
        t_s: times, s, uniform. Shape: (T,).
        contact: left, right in contact. Shape: (T, 2), bool.
        foot_pos_w: left, right foot position, m. Shape: (T, 2, 3).
        support_substeps: per sample, [physics steps, of them with the left foot in contact,
            the right, both] since the previous sample (``Rollout.support_substeps``). Shape:
            (T, 4), int, or None.

    Returns:
        A dict of floats (None where too few touchdowns).
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    c = np.asarray(contact, dtype=bool)
    p = np.asarray(foot_pos_w, dtype=np.float64)
    n = len(t_s)
    out: dict = {"samples": int(n)}
    if n < 2:
        return out
    dt = np.diff(t_s)
    if support_substeps is not None and np.sum(np.asarray(support_substeps)[:, 0]) > 0:
        steps, left, right, both_n = np.sum(np.asarray(support_substeps, dtype=np.int64), axis=0)
        if not 0 <= both_n <= min(left, right) <= max(left, right) <= steps:
            raise ValueError(f"support_substeps: counts [steps, left, right, both] {[steps, left, right, both_n]} "
                             "need 0 <= both <= left, right <= steps")
        both_f, none_f = both_n / steps, (steps - left - right + both_n) / steps
        duty = [left / steps, right / steps]
        out["support_rate_hz"] = float(steps / (n * np.median(dt)))
    else:
        both_f, none_f = float((c[:, 0] & c[:, 1]).mean()), float((~c[:, 0] & ~c[:, 1]).mean())
        duty = [float(c[:, 0].mean()), float(c[:, 1].mean())]
        out["support_rate_hz"] = float(1.0 / np.median(dt))
    out["double_support_fraction"] = float(both_f)
    out["flight_fraction"] = float(none_f)
    out["single_support_fraction"] = float(1.0 - both_f - none_f)
    per_foot = []
    slips = []
    for f in range(2):
        td = touchdowns(c[:, f], t_s, min_air_s)
        st = np.diff(t_s[td]) if td.size >= 2 else np.zeros(0)
        sl = np.linalg.norm(np.diff(p[td, f, :2], axis=0), axis=1) if td.size >= 2 else np.zeros(0)
        per_foot.append({"td": td, "stride_time": st, "stride_length": sl, "duty": float(duty[f])})
        stance = c[:-1, f] & c[1:, f]
        v = np.linalg.norm(np.diff(p[:, f, :2], axis=0), axis=1) / dt
        slips.append(v[stance])
    st_all = np.concatenate([pf["stride_time"] for pf in per_foot])
    sl_all = np.concatenate([pf["stride_length"] for pf in per_foot])
    out["stride_time_s"] = float(st_all.mean()) if st_all.size else None
    out["stride_length_m"] = float(sl_all.mean()) if sl_all.size else None
    out["cadence_spm"] = float(120.0 / st_all.mean()) if st_all.size else None
    slip = np.concatenate(slips)
    out["foot_slip_mps"] = float(slip.mean()) if slip.size else None
    out["asymmetry_duty"] = _asym(per_foot[0]["duty"], per_foot[1]["duty"])
    lens = [float(pf["stride_length"].mean()) if pf["stride_length"].size else None for pf in per_foot]
    out["asymmetry_stride_length"] = _asym(*lens)
    out["asymmetry_step_time"] = _asym(*_step_times(t_s, per_foot[0]["td"], per_foot[1]["td"]))
    return out


def _step_times(t_s: np.ndarray, td_left: np.ndarray, td_right: np.ndarray) -> tuple[float | None, float | None]:
    """Mean time from each left touchdown to the next right one, and from right to next left."""
    def mean_next(a: np.ndarray, b: np.ndarray) -> float | None:
        gaps = []
        for i in a:
            later = b[b > i]
            if later.size:
                gaps.append(t_s[later[0]] - t_s[i])
        return float(np.mean(gaps)) if gaps else None
    return mean_next(td_left, td_right), mean_next(td_right, td_left)


def gate_stats(gate_per_rollout: list[np.ndarray], threshold: float, num_bins: int = 40) -> dict:
    """Histogram of |g_z + 1| over all samples and the share of transitions on each branch.

    A transition (s_t, s_t+1) is routed by s_t (as in training), so each rollout contributes its
    samples but its last to the branch shares; the histogram uses every sample.

    Args:
        gate_per_rollout: |g_z + 1| of each rollout. Shapes: (T_i,).
        threshold: rec when |g_z + 1| > threshold.
        num_bins: equal bins over [0, 2].

    Returns:
        {threshold, bin_edges, counts, samples, transitions, share_rec, share_loco}.
    """
    allg = np.concatenate([np.asarray(g, dtype=np.float64) for g in gate_per_rollout]) if gate_per_rollout else np.zeros(0)
    edges = np.linspace(0.0, 2.0, num_bins + 1)
    counts, _ = np.histogram(np.clip(allg, 0.0, 2.0), bins=edges)
    first = [np.asarray(g)[:-1] for g in gate_per_rollout if len(g) > 1]
    tr = np.concatenate(first) if first else np.zeros(0)
    rec = float((tr > threshold).mean()) if tr.size else None
    return {
        "threshold": float(threshold),
        "bin_edges": [float(e) for e in edges],
        "counts": [int(c) for c in counts],
        "samples": int(allg.size),
        "transitions": int(tr.size),
        "share_rec": rec,
        "share_loco": None if rec is None else float(1.0 - rec),
    }


WILSON_Z95 = 1.959963984540054
"""The standard normal's 97.5 % quantile: a two-sided 95 % interval."""


def wilson_ci95(successes: int, trials: int) -> list[float] | None:
    """Wilson score 95 % interval [lo, hi] of a success rate (``successes`` of ``trials``); None for
    no trials. Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or
    ``trials`` successes."""
    if trials <= 0:
        return None
    z, n, p = WILSON_Z95, float(trials), successes / float(trials)
    den = 1.0 + z * z / n
    mid = (p + z * z / (2.0 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / den
    # at 0 and ``trials`` successes the bound is exactly 0 / 1 (mid -+ half in exact arithmetic)
    return [0.0 if successes == 0 else mid - half, 1.0 if successes == trials else mid + half]


def sign_test_p(wins: int, losses: int) -> float | None:
    """Exact two-sided sign test: the probability, with wins and losses equally likely, of a split
    at least as uneven as ``wins`` : ``losses`` (ties left out beforehand). None for no pairs."""
    n = wins + losses
    if n == 0:
        return None
    k = min(wins, losses)
    return min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n)


PAIRED_BOOTSTRAP = 10_000
"""Resamples of the paired bootstrap (``paired_times``)."""


def paired_times(base: dict[str, float | None], other: dict[str, float | None], seed: int = 0) -> dict:
    """Two policies on the same start poses (trial name -> time, None where it failed): the
    poses both finished, ``other`` minus ``base``'s time on each; its median with a 95 % percentile
    bootstrap interval over the pairs (``PAIRED_BOOTSTRAP`` resamples, numpy generator ``seed``);
    the poses ``other`` was faster / slower / equal on and the sign test's p (``sign_test_p``);
    and the poses only one of them failed. Trials present in only one are left out
    (``pairs`` counts the shared ones)."""
    names = sorted(set(base) & set(other))
    both = [n for n in names if base[n] is not None and other[n] is not None]
    d = np.array([other[n] - base[n] for n in both], dtype=np.float64)
    faster, slower = int((d < 0).sum()), int((d > 0).sum())
    out = {"pairs": len(names), "both_succeeded": len(both), "faster": faster, "slower": slower,
           "equal": len(both) - faster - slower, "sign_test_p": sign_test_p(faster, slower),
           "failed_only_base": sum(base[n] is None and other[n] is not None for n in names),
           "failed_only_other": sum(other[n] is None and base[n] is not None for n in names),
           "median_diff_s": None, "median_diff_ci95": None}
    if len(d):
        rng = np.random.default_rng(seed)
        boot = np.median(d[rng.integers(0, len(d), size=(PAIRED_BOOTSTRAP, len(d)))], axis=1)
        out["median_diff_s"] = float(np.median(d))
        out["median_diff_ci95"] = [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
    return out


def yaw_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    """Heading of the pelvis x axis in the world xy plane, rad, unwrapped over time. Shape: (T,)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.unwrap(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def window_drift(t_s: np.ndarray, vel_b: np.ndarray, ang_vel_b: np.ndarray, quat_wxyz: np.ndarray,
                 target: np.ndarray, t0_s: float, t1_s: float, settle_s: float) -> dict:
    """Per-axis figures of one command window (the samples of ``window_tracking_error``).

    Returns {err_vx_mps: |mean v_b,x - vx_cmd|, lateral_drift_mps: mean v_b,y where vy is not
    commanded (else None), yaw_drift_rps: mean w_b,z where wz is not commanded (else None),
    heading_change_rad: the pelvis heading at the window's last sample minus at its first}; all
    None for an empty window. Shapes as ``window_tracking_error``; quat_wxyz (T, 4)."""
    m = (t_s >= t0_s + settle_s - 1e-9) & (t_s < t1_s - 1e-9)
    if not m.any():
        return {"err_vx_mps": None, "lateral_drift_mps": None, "yaw_drift_rps": None, "heading_change_rad": None}
    yaw = yaw_rad(quat_wxyz[m])
    return {"err_vx_mps": float(abs(vel_b[m, 0].mean() - target[0])),
            "lateral_drift_mps": float(vel_b[m, 1].mean()) if target[1] == 0.0 else None,
            "yaw_drift_rps": float(ang_vel_b[m, 2].mean()) if target[2] == 0.0 else None,
            "heading_change_rad": float(yaw[-1] - yaw[0])}


def load_stats(tau: np.ndarray, limit: np.ndarray) -> dict:
    """Joint load of a stretch of samples: per joint, mean and p95 of |tau| / limit and the share of
    samples at the limit (|tau| >= (1 - 1e-6) limit: the PD's clamp).

    Args:
        tau: applied joint torques, N m. Shape: (T, J).
        limit: the effort limits the clamp used, N m. Shape: (J,).

    Returns:
        {mean, p95, at_limit}: lists of J floats; None entries when T = 0.
    """
    tau = np.abs(np.asarray(tau, dtype=np.float64))
    if tau.shape[0] == 0:
        return {"mean": [None] * tau.shape[1], "p95": [None] * tau.shape[1], "at_limit": [None] * tau.shape[1]}
    r = tau / np.asarray(limit, dtype=np.float64)
    return {"mean": r.mean(axis=0).tolist(), "p95": np.percentile(r, 95, axis=0).tolist(),
            "at_limit": (r >= 1.0 - 1e-6).mean(axis=0).tolist()}


def impacts(force_n: np.ndarray, threshold_n: float) -> int:
    """Number of impacts: rising edges of ``force_n > threshold_n`` (a run of samples above the
    threshold is one impact). Shape: (T,)."""
    above = np.asarray(force_n, dtype=np.float64) > threshold_n
    return int(above[0]) + int(np.count_nonzero(above[1:] & ~above[:-1])) if above.size else 0


def gentleness(t_s: np.ndarray, joint_vel: np.ndarray, base_lin_vel_w: np.ndarray, nonfoot_force_n: np.ndarray,
               threshold_n: float, t_end_s: float | None = None) -> dict:
    """How violent a get-up is, over the samples with t <= t_end_s (default: all).

    Returns {peak_joint_speed_rps: max |dq| over joints and samples, peak_joint: its motor index,
    peak_base_acc_mps2: max ||dv/dt|| of the pelvis velocity by finite differences of the samples
    (gravity not removed: it is a velocity change), impacts: ``impacts(nonfoot_force_n,
    threshold_n)``, peak_nonfoot_force_n}. Shapes: (T,), (T, 29), (T, 3), (T,)."""
    m = np.ones(len(t_s), dtype=bool) if t_end_s is None else np.asarray(t_s) <= t_end_s + 1e-9
    if m.sum() < 2:
        return {"peak_joint_speed_rps": None, "peak_joint": None, "peak_base_acc_mps2": None, "impacts": 0,
                "peak_nonfoot_force_n": None}
    dq = np.abs(np.asarray(joint_vel)[m])
    k = int(np.argmax(dq.max(axis=0)))
    acc = np.linalg.norm(np.diff(np.asarray(base_lin_vel_w)[m], axis=0), axis=1) / np.diff(np.asarray(t_s)[m])
    f = np.asarray(nonfoot_force_n)[m]
    return {"peak_joint_speed_rps": float(dq.max()), "peak_joint": k, "peak_base_acc_mps2": float(acc.max()),
            "impacts": impacts(f, threshold_n), "peak_nonfoot_force_n": float(f.max())}
