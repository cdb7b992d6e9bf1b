"""Evaluation metrics on synthetic trajectories with hand-derived answers."""

import math

import numpy as np
import pytest

from sdamp.eval import metrics as M
from sdamp.robot import standing as ST

DT = 0.02


def yaw_quat(yaw: float, n: int) -> np.ndarray:
    return np.tile([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], (n, 1))


def test_body_frame_velocity_of_a_yawed_robot():
    # Heading 90 deg: world +y is body +x, world +x is body -y.
    q = yaw_quat(math.pi / 2, 2)
    v = M.quat_rotate_inverse(q, np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(v, [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], atol=1e-12)


def test_projected_gravity_and_tilt_lying_on_the_back():
    h = math.sqrt(0.5)
    q = np.array([[1.0, 0, 0, 0], [h, 0.0, -h, 0.0]])   # upright; rotated -90 deg about y (supine)
    g = M.projected_gravity(q)
    np.testing.assert_allclose(g[0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(g[1], [-1, 0, 0], atol=1e-12)  # gravity along body -x: face up
    np.testing.assert_allclose(M.tilt_rad(q), [0.0, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(M.gate_signal(g[:, 2]), [0.0, 1.0], atol=1e-12)


def test_gate_signal_matches_the_training_gate():
    torch = pytest.importorskip("torch")
    from sdamp.robot.gate import gate_signal, route_rec
    gz = np.linspace(-1.0, 1.0, 101)
    np.testing.assert_allclose(M.gate_signal(gz), gate_signal(torch.from_numpy(gz)).numpy(), atol=0)
    stats = M.gate_stats([M.gate_signal(gz)], 0.6)
    assert stats["share_rec"] == pytest.approx(route_rec(torch.from_numpy(gz[:-1]), 0.6).double().mean().item())


def test_tracking_error_of_a_known_speed():
    # Body moves at 0.8 m/s along body x, heading 30 deg, command 1.0: error 0.2 after the settle.
    n = 300
    t = np.arange(n) * DT
    yaw = math.radians(30)
    q = yaw_quat(yaw, n)
    v_w = np.tile([0.8 * math.cos(yaw), 0.8 * math.sin(yaw), 0.0], (n, 1))
    v_w[:75] = 0.0  # still during the first 1.5 s of the window: excluded by the settle
    vb = M.quat_rotate_inverse(q, v_w)
    w = np.zeros((n, 3))
    w[:, 2] = 0.1
    e = M.window_tracking_error(t, vb, w, np.array([1.0, 0.0, 0.3]), 0.0, 6.0, 1.5)
    assert e["err_mps"] == pytest.approx(0.2, abs=1e-12)
    assert e["err_wz_rps"] == pytest.approx(0.2, abs=1e-12)
    assert e["mean_vx_mps"] == pytest.approx(0.8, abs=1e-12)
    assert e["mean_vy_mps"] == pytest.approx(0.0, abs=1e-12)   # all along body x
    assert e["mean_wz_rps"] == pytest.approx(0.1, abs=1e-12)   # the 0.1 rad/s it turns, 0.2 short of 0.3
    assert e["samples"] == 225  # t in [1.5, 6.0) at 50 Hz


def test_lateral_error_is_the_norm_of_both_axes():
    n = 100
    t = np.arange(n) * DT
    vb = np.tile([0.3, 0.4, 0.0], (n, 1))
    e = M.window_tracking_error(t, vb, np.zeros((n, 3)), np.array([0.0, 0.0, 0.0]), 0.0, 2.0, 0.0)
    assert e["err_mps"] == pytest.approx(0.5)


def stand_up_profile(t_up: float, n: int = 600):
    """Pelvis at 0.1 m, then at t_up jumps to 0.75 m; tilt 90 deg then 5 deg."""
    t = np.arange(n) * DT
    h = np.where(t >= t_up - 1e-9, 0.75, 0.1)
    tilt = np.where(t >= t_up - 1e-9, math.radians(5), math.radians(90))
    return t, h, tilt


def test_time_to_stand_is_the_start_of_the_hold():
    t, h, tilt = stand_up_profile(3.2)
    assert ST.time_to_stand(t, h, tilt) == pytest.approx(3.2)


def test_a_stand_that_ends_after_the_horizon_fails_and_one_just_inside_succeeds():
    t, h, tilt = stand_up_profile(8.02, n=520)
    assert ST.time_to_stand(t, h, tilt) is None            # hold would end at 10.02 s > 10 s
    t, h, tilt = stand_up_profile(8.0, n=520)
    assert ST.time_to_stand(t, h, tilt) == pytest.approx(8.0)  # hold [8.0, 10.0] inside


def test_too_short_a_stand_does_not_count_but_a_later_one_does():
    t = np.arange(600) * DT
    h = np.full(600, 0.1)
    h[(t >= 1.0) & (t < 2.5)] = 0.75   # 1.5 s: too short
    h[t >= 4.0] = 0.75
    tilt = np.zeros(600)
    assert ST.time_to_stand(t, h, tilt) == pytest.approx(4.0)


def test_tilted_above_25_deg_is_not_standing():
    t, h, _ = stand_up_profile(1.0)
    tilt = np.full_like(t, math.radians(26))
    assert ST.time_to_stand(t, h, tilt) is None
    tilt = np.full_like(t, math.radians(24.9))
    assert ST.time_to_stand(t, h, tilt) == pytest.approx(1.0)


def test_time_to_stand_from_a_later_start():
    t, h, tilt = stand_up_profile(7.0, n=1000)
    assert ST.time_to_stand(t, h, tilt, start_s=5.0) == pytest.approx(2.0)


def test_host_criterion():
    assert ST.host_success(np.array([0.1, 0.4, 0.71, 0.6, 0.5, 0.72]))       # never below 0.5 after 0.71
    assert not ST.host_success(np.array([0.1, 0.71, 0.49, 0.75]))            # dips below 0.5 afterwards
    assert not ST.host_success(np.array([0.1, 0.69, 0.7, 0.7]))              # never strictly above 0.7
    assert ST.host_success(np.array([0.45, 0.72]))                           # below 0.5 before is fine


def test_summary_of_times_uses_numpy_percentiles_of_the_successes():
    s = M.summarize_times([1.0, None, 2.0, 3.0, None])
    assert s["trials"] == 5 and s["success_rate"] == pytest.approx(0.6)
    assert s["median_time_s"] == 2.0
    assert s["p90_time_s"] == pytest.approx(2.8)   # linear: 1 + 0.9 * 2 * (positions) -> 2.8
    assert M.summarize_times([None, None])["median_time_s"] is None


def synthetic_gait(period_s: float, duty: float, offset: float, speed: float, slip: float, n_periods: int = 6):
    """Both feet with contact duty ``duty`` of ``period_s``, the right foot offset by ``offset``
    of a period. A foot in stance moves at ``slip`` m/s along x; in swing it catches up so that each
    touchdown is ``speed * period_s`` ahead of the last one."""
    n = int(round(n_periods * period_s / DT))
    t = np.arange(n) * DT
    contact = np.zeros((n, 2), dtype=bool)
    pos = np.zeros((n, 2, 3))
    for f, off in enumerate((0.0, offset)):
        phase = ((t / period_s) - off) % 1.0
        contact[:, f] = phase < duty - 1e-9
        cycle = np.floor((t / period_s) - off)
        stance_x = cycle * speed * period_s + slip * phase * period_s
        swing_frac = np.clip((phase - duty) / (1.0 - duty), 0, 1)
        end_stance = cycle * speed * period_s + slip * duty * period_s
        swing_x = end_stance + swing_frac * ((cycle + 1) * speed * period_s - end_stance)
        pos[:, f, 0] = np.where(contact[:, f], stance_x, swing_x)
        pos[:, f, 1] = 0.1 if f == 0 else -0.1
    return t, contact, pos


def test_walking_gait_with_known_double_support():
    # Period 1 s, each foot 60 % in contact, half a period apart: double support 2 x 10 % = 20 %.
    t, c, p = synthetic_gait(period_s=1.0, duty=0.6, offset=0.5, speed=1.0, slip=0.0)
    g = M.gait_stats(t, c, p)
    assert g["double_support_fraction"] == pytest.approx(0.2, abs=1e-12)
    assert g["flight_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert g["single_support_fraction"] == pytest.approx(0.8, abs=1e-12)
    assert g["stride_time_s"] == pytest.approx(1.0)
    assert g["cadence_spm"] == pytest.approx(120.0)
    assert g["stride_length_m"] == pytest.approx(1.0)
    assert g["foot_slip_mps"] == pytest.approx(0.0, abs=1e-12)
    assert g["asymmetry_duty"] == pytest.approx(0.0, abs=1e-12)
    assert g["asymmetry_step_time"] == pytest.approx(0.0, abs=1e-12)


def test_running_gait_with_known_flight_and_slip():
    # Period 0.6 s, duty 0.4, half a period apart: each foot 40 %, no overlap, flight 20 %.
    t, c, p = synthetic_gait(period_s=0.6, duty=0.4, offset=0.5, speed=2.5, slip=0.05)
    g = M.gait_stats(t, c, p)
    assert g["double_support_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert g["flight_fraction"] == pytest.approx(0.2, abs=1e-12)
    assert g["cadence_spm"] == pytest.approx(200.0)
    assert g["stride_length_m"] == pytest.approx(1.5)
    assert g["foot_slip_mps"] == pytest.approx(0.05, rel=1e-9)


def test_limping_gait_is_asymmetric():
    # Right foot touches down 0.3 of a period after the left: step times 0.3 s and 0.7 s.
    t, c, p = synthetic_gait(period_s=1.0, duty=0.6, offset=0.3, speed=1.0, slip=0.0)
    g = M.gait_stats(t, c, p)
    assert g["asymmetry_step_time"] == pytest.approx(abs(0.3 - 0.7) / 0.5)
    assert g["asymmetry_duty"] == pytest.approx(0.0, abs=1e-12)


def test_touchdowns_are_rising_edges():
    np.testing.assert_array_equal(M.touchdowns(np.array([1, 1, 0, 0, 1, 0, 1], dtype=bool)), [4, 6])


def test_touchdowns_after_a_short_contact_gap_are_not_steps():
    c = np.array([0, 1, 1, 0, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0, 1], dtype=bool)
    t = np.arange(c.size) * DT
    # rises at 1 (no contact before: counts), 4 (0.04 s after the contact at 2), 8 (0.06 s),
    # 14 (0.10 s after the contact at 9); 0.08 s of air keeps 1 and 14 only
    np.testing.assert_array_equal(M.touchdowns(c, t, 0.08), [1, 14])
    np.testing.assert_array_equal(M.touchdowns(c, t, 0.06), [1, 8, 14])  # the bound itself counts
    np.testing.assert_array_equal(M.touchdowns(c, t), [1, 4, 8, 14])  # no bound: every rising edge


def test_a_one_sample_gap_inside_a_stance_leaves_stride_and_cadence_alone():
    # The running gait of test_running_gait_with_known_flight_and_slip with the left foot losing
    # contact for one sample in the middle of every stance: strides, cadence and stride length stay
    # the hand-derived ones (0.6 s, 200 steps/min, 1.5 m); the per-sample flight share counts the
    # lost samples (one per 0.6 s cycle of 30 samples: 0.2 + 1/30).
    t, c, p = synthetic_gait(period_s=0.6, duty=0.4, offset=0.5, speed=2.5, slip=0.0)
    rises = M.touchdowns(c[:, 0])
    c[rises[rises + 6 < len(t)] + 6, 0] = False
    g = M.gait_stats(t, c, p)
    assert g["cadence_spm"] == pytest.approx(200.0)
    assert g["stride_length_m"] == pytest.approx(1.5, abs=0.01)
    assert g["flight_fraction"] == pytest.approx(0.2 + 1 / 30, abs=0.01)
    raw = M.gait_stats(t, c, p, min_air_s=0.0)  # every rising edge a step: the split stances
    assert raw["cadence_spm"] > 250.0


def test_support_shares_come_from_the_physics_rate_counts_when_given():
    # A walk at 200 Hz: period 152 physics steps (0.76 s), each foot in contact 83 of them, the
    # right half a period after the left: double support 2 x 7 = 14 of 152 steps. The 50 Hz
    # samples (every 4th physics step, the last of each policy step) catch one step of each
    # 7-step double support: 2 of 38 samples. The counts per sample give the 200 Hz share.
    fine = np.arange(6 * 152)
    c_fine = np.stack([(fine % 152) < 83, ((fine - 76) % 152) < 83], axis=1)
    rows = c_fine.reshape(-1, 4, 2)
    support = np.stack([np.full(len(rows), 4), rows[:, :, 0].sum(1), rows[:, :, 1].sum(1),
                        (rows[:, :, 0] & rows[:, :, 1]).sum(1)], axis=1)
    c = rows[:, -1, :]
    t = np.arange(len(rows)) * DT
    p = np.zeros((len(rows), 2, 3))
    sampled = M.gait_stats(t, c, p)
    assert sampled["double_support_fraction"] == pytest.approx(2 / 38, abs=1e-12)
    assert sampled["support_rate_hz"] == pytest.approx(50.0)
    g = M.gait_stats(t, c, p, support_substeps=support)
    assert g["double_support_fraction"] == pytest.approx(14 / 152, abs=1e-12)
    assert g["flight_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert g["single_support_fraction"] == pytest.approx(1 - 14 / 152, abs=1e-12)
    assert g["support_rate_hz"] == pytest.approx(200.0)
    assert g["asymmetry_duty"] == pytest.approx(0.0, abs=1e-12)
    assert g["stride_time_s"] == sampled["stride_time_s"]  # strides still from the samples' touchdowns
    bad = support.copy()
    bad[:, 3] = 4  # both feet down at every step: more than either foot alone
    with pytest.raises(ValueError, match="support_substeps"):
        M.gait_stats(t, c, p, support_substeps=bad)


def test_gait_without_steps_reports_none_not_nan():
    t = np.arange(50) * DT
    g = M.gait_stats(t, np.ones((50, 2), dtype=bool), np.zeros((50, 2, 3)))
    assert g["double_support_fraction"] == 1.0
    assert g["stride_length_m"] is None and g["cadence_spm"] is None


def test_gate_stats_histogram_and_shares():
    g1 = np.array([0.0, 0.1, 0.7, 1.0])   # transitions routed by the first three: 1 of 3 rec
    g2 = np.array([1.5, 0.2])             # one transition: rec
    s = M.gate_stats([g1, g2], 0.6, num_bins=4)
    assert s["counts"] == [3, 1, 1, 1]    # bins of 0.5 over [0, 2]: 0,0.1,0.2 | 0.7 | 1.0 | 1.5
    assert s["transitions"] == 4 and s["samples"] == 6
    assert s["share_rec"] == pytest.approx(0.5)
    assert s["share_loco"] == pytest.approx(0.5)


def test_fallen_by_height_or_gate():
    f = ST.fallen_mask(np.array([0.75, 0.40, 0.75]), np.array([0.1, 0.1, 0.61]))
    np.testing.assert_array_equal(f, [False, True, True])
    assert M.first_fall_time(np.array([0.0, 0.02, 0.04]), f) == 0.02
    assert M.first_fall_time(np.array([0.0, 0.02, 0.04]), np.zeros(3, bool)) is None


def test_wilson_interval_hand_derived():
    z2 = M.WILSON_Z95 ** 2
    assert M.wilson_ci95(0, 10) == [0.0, pytest.approx(z2 / (10 + z2))]     # k = 0: hi = z^2 / (n + z^2)
    assert M.wilson_ci95(10, 10) == [pytest.approx(10 / (10 + z2)), 1.0]    # k = n: lo = n / (n + z^2)
    lo, hi = M.wilson_ci95(5, 10)
    assert lo == pytest.approx(1.0 - hi) and lo < 0.5 < hi                # symmetric about p = 1/2
    lo3, hi3 = M.wilson_ci95(3, 10)
    lo7, hi7 = M.wilson_ci95(7, 10)
    assert (lo3, hi3) == (pytest.approx(1.0 - hi7), pytest.approx(1.0 - lo7))
    assert M.wilson_ci95(95, 100)[0] < 0.95 < M.wilson_ci95(95, 100)[1]
    assert M.wilson_ci95(0, 0) is None


def _yaw_quat(yaw):
    return np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)], axis=1)


def test_yaw_is_unwrapped_and_drift_figures_hand_derived():
    t = np.arange(0.0, 10.0, DT)
    yaw = 3.0 + 0.1 * t                                  # crosses +pi at t ~ 1.4 s
    np.testing.assert_allclose(M.yaw_rad(_yaw_quat(yaw)), yaw - 2 * math.pi * (yaw[0] > math.pi), atol=1e-9)
    vel = np.tile([0.45, 0.05, 0.0], (len(t), 1))
    ang = np.tile([0.0, 0.0, 0.1], (len(t), 1))
    d = M.window_drift(t, vel, ang, _yaw_quat(yaw), np.array([0.5, 0.0, 0.0]), 2.0, 10.0, 1.5)
    assert d["err_vx_mps"] == pytest.approx(0.05) and d["lateral_drift_mps"] == pytest.approx(0.05)
    assert d["yaw_drift_rps"] == pytest.approx(0.1)
    n = int(round((10.0 - 3.5) / DT))                   # samples 3.5 <= t < 10
    assert d["heading_change_rad"] == pytest.approx(0.1 * (n - 1) * DT)
    d = M.window_drift(t, vel, ang, _yaw_quat(yaw), np.array([0.0, 0.3, 1.0]), 2.0, 10.0, 1.5)
    assert d["lateral_drift_mps"] is None and d["yaw_drift_rps"] is None   # commanded axes are not drift
    assert M.window_drift(t, vel, ang, _yaw_quat(yaw), np.zeros(3), 20.0, 30.0, 1.5)["err_vx_mps"] is None


def test_load_impacts_and_gentleness_hand_derived():
    tau = np.array([[1.0, -2.0], [-3.0, 4.0], [2.0, 0.0], [4.0, -4.0]])
    s = M.load_stats(tau, np.array([4.0, 4.0]))
    assert s["mean"] == [pytest.approx(10 / 16), pytest.approx(10 / 16)]
    assert s["at_limit"] == [0.25, 0.5]
    assert s["p95"][0] == pytest.approx(np.percentile([0.25, 0.75, 0.5, 1.0], 95))
    assert M.impacts(np.array([0.0, 5.0, 5.0, 0.0, 6.0, 0.0]), 4.0) == 2
    assert M.impacts(np.array([9.0, 0.0]), 4.0) == 1 and M.impacts(np.array([]), 4.0) == 0
    t = np.arange(5) * DT
    dq = np.zeros((5, 29))
    dq[2, 7] = -12.0
    v = np.zeros((5, 3))
    v[3:, 2] = 0.5                                       # 0.5 m/s in one 20 ms sample: 25 m/s^2
    g = M.gentleness(t, dq, v, np.array([0.0, 500.0, 0.0, 0.0, 800.0]), 400.0)
    assert g == {"peak_joint_speed_rps": 12.0, "peak_joint": 7, "peak_base_acc_mps2": pytest.approx(25.0),
                 "impacts": 2, "peak_nonfoot_force_n": 800.0}
    assert M.gentleness(t, dq, v, np.zeros(5), 400.0, t_end_s=0.03)["peak_joint_speed_rps"] == 0.0


def test_sign_test_p_is_the_hand_computed_binomial_tail():
    assert M.sign_test_p(9, 1) == pytest.approx(2 * (1 + 10) / 1024)   # 0.021484375
    assert M.sign_test_p(1, 9) == M.sign_test_p(9, 1)
    assert M.sign_test_p(5, 5) == 1.0 and M.sign_test_p(0, 1) == 1.0
    assert M.sign_test_p(0, 0) is None


def test_paired_times_pairs_the_same_poses_and_counts_each_kind_of_difference():
    base = {"p0": 1.0, "p1": 2.0, "p2": 3.0, "p3": None, "p4": 1.5, "p5": 2.0, "only_base": 9.0}
    other = {"p0": 1.5, "p1": 2.5, "p2": 3.5, "p3": 2.0, "p4": None, "p5": 2.0, "only_other": 0.1}
    r = M.paired_times(base, other)
    assert (r["pairs"], r["both_succeeded"]) == (6, 4)
    assert (r["faster"], r["slower"], r["equal"]) == (0, 3, 1)
    assert (r["failed_only_base"], r["failed_only_other"]) == (1, 1)
    assert r["sign_test_p"] == pytest.approx(0.25)                   # 3 : 0, 2 * 1/8
    assert r["median_diff_s"] == pytest.approx(0.5)                  # diffs 0.5, 0.5, 0.5, 0
    lo, hi = r["median_diff_ci95"]
    assert 0.0 <= lo <= 0.5 <= hi == pytest.approx(0.5)
    assert M.paired_times(base, other) == r                          # seeded: the same interval
    # Identical differences: a degenerate interval at that difference.
    same = M.paired_times({"a": 1.0, "b": 2.0}, {"a": 1.25, "b": 2.25})
    assert same["median_diff_ci95"] == [pytest.approx(0.25), pytest.approx(0.25)]
    assert M.paired_times({"a": None}, {"a": None})["median_diff_s"] is None
