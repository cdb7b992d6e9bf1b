"""Task reward terms (paper eq. 1) against hand-computed values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdamp.config.env_cfg import ConfigError, EnvCfg, RewardCfg
from sdamp.envs import rewards as rw


def _inputs(n=2, **kw) -> rw.RewardInputs:
    base = dict(
        commands=np.zeros((n, 3)), base_lin_vel_b=np.zeros((n, 3)), base_ang_vel_b=np.zeros((n, 3)),
        gravity_b=np.tile([0.0, 0.0, -1.0], (n, 1)), base_height=np.full(n, 0.76), head_height=np.full(n, 1.2),
        joint_pos=np.zeros((n, 29)), joint_vel=np.zeros((n, 29)), joint_acc=np.zeros((n, 29)),
        action=np.zeros((n, 29)), last_action=np.zeros((n, 29)), torque=np.zeros((n, 4, 29)),
        joint_vel_sub=np.zeros((n, 4, 29)), fallen=np.zeros(n, bool), was_fallen=np.zeros(n, bool),
        default_joint_pos=np.zeros(29), base_height_target=0.76, head_height_target=1.2,
    )
    base.update(kw)
    return rw.RewardInputs(**base)


def test_tracking_is_an_exponential_kernel_counted_only_upright():
    cfg = RewardCfg()
    x = _inputs(commands=np.array([[1.0, 0.0, 0.5], [1.0, 0.0, 0.5]]),
                base_lin_vel_b=np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]),
                base_ang_vel_b=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
                fallen=np.array([False, True]))
    np.testing.assert_allclose(rw.track_lin_vel_xy(x, cfg), [math.exp(-0.25 / 0.25), 0.0])
    np.testing.assert_allclose(rw.track_ang_vel_z(x, cfg), [math.exp(-0.25 / 0.25), 0.0])


def test_relative_tracking_sigma_widens_only_fast_commands():
    cfg = RewardCfg(tracking_sigma_lin_rel=0.5)
    # commands 3.0 and 1.0 m/s, both 1.56 m/s short: sigma max(0.5, 0.5 x 3.0) = 1.5 and
    # max(0.5, 0.5 x 1.0) = 0.5 (unchanged); the fixed-sigma default pays exp(-1.56^2 / 0.25)
    x = _inputs(commands=np.array([[3.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
                base_lin_vel_b=np.array([[1.44, 0.0, 0.0], [-0.56, 0.0, 0.0]]),
                base_ang_vel_b=np.zeros((2, 3)), fallen=np.array([False, False]))
    np.testing.assert_allclose(rw.track_lin_vel_xy(x, cfg), [math.exp(-1.56**2 / 1.5**2), math.exp(-1.56**2 / 0.25)])
    np.testing.assert_allclose(rw.track_lin_vel_xy(x, RewardCfg()), [math.exp(-1.56**2 / 0.25)] * 2)


def test_energy_torque_and_smoothness():
    cfg = RewardCfg()
    torque = np.zeros((1, 4, 29))
    torque[0, :, 0] = [10.0, -10.0, 10.0, -10.0]
    dq = np.zeros((1, 4, 29))
    dq[0, :, 0] = [1.0, 1.0, -2.0, 0.0]
    x = _inputs(1, torque=torque, joint_vel_sub=dq, action=np.ones((1, 29)), last_action=np.zeros((1, 29)),
                joint_acc=np.full((1, 29), 2.0))
    assert rw.energy(x, cfg)[0] == pytest.approx((10 + 10 + 20 + 0) / 4)
    assert rw.torque_sq(x, cfg)[0] == pytest.approx(100.0)
    assert rw.action_rate(x, cfg)[0] == pytest.approx(29.0)
    assert rw.joint_acc(x, cfg)[0] == pytest.approx(29 * 4.0)


def test_torque_load_weighs_each_joint_by_its_own_limit():
    """A left shoulder roll (25 N m motor) at 20 N m and a knee (139 N m) at 27.8 N m: 0.8^2 + 0.2^2,
    though the knee's torque is the larger; averaged over the substeps (half of them at zero)."""
    from sdamp.robot import g1

    shoulder, knee = g1.JOINT_NAMES.index("left_shoulder_roll_joint"), g1.JOINT_NAMES.index("left_knee_joint")
    assert (g1.EFFORT_LIMIT[shoulder], g1.EFFORT_LIMIT[knee]) == (25.0, 139.0)
    torque = np.zeros((1, 4, 29))
    torque[0, :2, shoulder] = 20.0
    torque[0, :2, knee] = -27.8
    x = _inputs(1, torque=torque)
    assert rw.torque_load(x, RewardCfg())[0] == pytest.approx((0.8**2 + 0.2**2) / 2)
    assert rw.REWARD_GROUPS["torque_load"] == "C_energy" and "torque_load" not in RewardCfg().weights  # off by default


def test_posture_and_recovery_terms():
    cfg = RewardCfg()
    lying = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    x = _inputs(gravity_b=lying, base_height=np.array([0.19, 0.76]), head_height=np.array([0.3, 1.2]),
                fallen=np.array([True, False]), joint_pos=np.full((2, 29), 0.1))
    np.testing.assert_allclose(rw.upright(x, cfg), [0.5, 1.0])
    np.testing.assert_allclose(rw.recovery_upright(x, cfg), [0.5, 0.0])
    np.testing.assert_allclose(rw.recovery_upright_lifted(x, cfg), [0.5 * 0.25, 0.0])
    sitting = _inputs(1, gravity_b=np.array([[0.0, 0.0, -1.0]]), base_height=np.array([0.152]),
                      head_height=np.array([0.5]), fallen=np.array([True]))
    assert rw.recovery_upright(sitting, cfg)[0] == pytest.approx(1.0)           # sitting upright: full pay
    assert rw.recovery_upright_lifted(sitting, cfg)[0] == pytest.approx(0.2)    # 0.152 / 0.76 of it
    with pytest.raises(ValueError, match="torso_up_z"):
        rw.recovery_torso_up(sitting, cfg)
    # the torso 76 deg from vertical (z . z = 0.24), head at 0.3 m: (1.24 / 2) * (0.3 / 1.2); upright torso, head 0.6 m: 1 * 0.5
    torso = _inputs(gravity_b=np.tile([0.0, 0.0, -0.82], (2, 1)), base_height=np.array([0.15, 0.3]),
                    head_height=np.array([0.3, 0.6]), fallen=np.array([True, True]), torso_up_z=np.array([0.24, 1.0]))
    np.testing.assert_allclose(rw.recovery_torso_up(torso, cfg), [0.62 * 0.25, 0.5])
    np.testing.assert_allclose(rw.recovery_height(x, cfg), [0.5 * (0.25 + 0.25), 0.0])
    np.testing.assert_allclose(rw.base_height(x, cfg), [0.0, 1.0])
    np.testing.assert_allclose(rw.default_pose(x, cfg), [0.0, 29 * 0.01])


def test_body_motion_costs_count_only_upright():
    cfg = RewardCfg()
    s30 = math.sin(math.radians(30.0))
    x = _inputs(base_lin_vel_b=np.array([[0.3, 0.2, 1.2], [0.0, 0.0, 1.2]]),
                base_ang_vel_b=np.array([[2.0, -1.0, 5.0], [2.0, 0.0, 0.0]]),
                gravity_b=np.array([[s30, 0.0, -math.cos(math.radians(30.0))], [1.0, 0.0, 0.0]]),
                fallen=np.array([False, True]))
    np.testing.assert_allclose(rw.lin_vel_z(x, cfg), [1.44, 0.0])       # a 1.2 m/s pop-up
    np.testing.assert_allclose(rw.ang_vel_xy(x, cfg), [5.0, 0.0])       # yaw rate not counted
    np.testing.assert_allclose(rw.orientation(x, cfg), [0.25, 0.0])     # sin^2(30 deg)


def test_stand_still_costs_joint_speed_only_at_a_zero_command_and_upright():
    cfg = RewardCfg()
    qd = np.zeros((4, 29))
    qd[:, 0], qd[:, 28] = 3.0, -4.0                                  # 9 + 16 = 25 (rad/s)^2
    x = _inputs(n=4, joint_vel=qd, fallen=np.array([False, False, False, True]),
                commands=np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(rw.stand_still(x, cfg), [25.0, 0.0, 0.0, 0.0])  # walking, turning, fallen: 0
    x = _inputs(n=1, joint_vel=qd[:1], commands=np.array([[0.1, 0.0, -0.1]]))  # at the threshold: not commanded
    np.testing.assert_allclose(rw.stand_still(x, cfg), [25.0])
    assert rw.REWARD_GROUPS["stand_still"] == "R_posture" and "stand_still" not in RewardCfg().weights


def test_fall_costs_and_fallen_definition():
    cfg = RewardCfg()
    g = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -0.4], [0.0, 0.0, -0.3999], [0.0, 0.0, -1.0]])
    fallen = rw.is_fallen(g, np.array([0.76, 0.76, 0.76, 0.3]), 0.6, 0.4)
    assert fallen.tolist() == [False, False, True, True]  # strict > 0.6, or pelvis below 0.4 m
    x = _inputs(4, fallen=fallen, was_fallen=np.array([False, False, False, True]))
    np.testing.assert_allclose(rw.fallen(x, cfg), [0, 0, 1, 1])
    np.testing.assert_allclose(rw.fall_event(x, cfg), [0, 0, 1, 0])


def test_manager_sums_registered_terms_with_weights():
    cfg = RewardCfg(weights={"upright": 2.0, "fallen": -0.5})
    x = _inputs(gravity_b=np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), fallen=np.array([True, False]))
    total, parts = rw.RewardManager(cfg).compute(x)
    np.testing.assert_allclose(total, [2.0 * 0.5 - 0.5, 2.0])
    assert set(parts) == {"upright", "fallen"}
    assert set(rw.REWARD_GROUPS) == set(rw.REWARD_TERMS) and set(RewardCfg().weights) <= set(rw.REWARD_TERMS)


def test_a_good_walking_step_earns_order_one():
    """Footing: rewards are per step (not times dt); perfect tracking while upright gives
    w_lin + w_ang + w_upright + w_height = 1.9 before small costs, the same order as the AMP
    term 0.5 * log(2) = 0.35 at D = 0.5."""
    cfg = RewardCfg()
    x = _inputs(1, commands=np.array([[1.0, 0.0, 0.0]]), base_lin_vel_b=np.array([[1.0, 0.0, 0.0]]))
    total, _ = rw.RewardManager(cfg).compute(x)
    assert 1.0 <= total[0] <= 3.0


def test_feet_air_time_pays_capped_swing_time_at_touchdown_when_commanded():
    cfg = RewardCfg()  # cap 0.5 s
    x = _inputs(n=4, commands=np.array([[0.5, 0, 0], [0.5, 0, 0], [0.0, 0, 0], [0.0, 0, 0.5]]),
                touchdown_air_time=np.array([[0.3, 0.0], [0.8, 0.2], [0.3, 0.3], [0.0, 0.4]]),
                fallen=np.array([False, False, False, False]))
    # 0.3; min(0.8, 0.5) + 0.2; standing command pays nothing; a yaw command counts as moving.
    np.testing.assert_allclose(rw.feet_air_time(x, cfg), [0.3, 0.7, 0.0, 0.4])
    x.fallen = np.array([True, False, False, False])
    assert rw.feet_air_time(x, cfg)[0] == 0.0
    with pytest.raises(ValueError, match="touchdown_air_time"):
        rw.feet_air_time(_inputs(), cfg)


def test_gait_contact_counts_feet_matching_the_clock():
    cfg = RewardCfg()  # stance while the leg's phase < 0.55; the right leg half a cycle behind
    walk = [0.5, 0.0, 0.0]
    x = _inputs(n=5, commands=np.array([walk, walk, walk, [0.0, 0.0, 0.0], walk]),
                gait_phase=np.array([0.2, 0.2, 0.7, 0.7, 0.2]),
                contact=np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]),
                fallen=np.array([False, False, False, False, True]))
    # phase 0.2: left stance (0.2), right swing (0.7) -> [1, 0] matches both; both down matches one;
    # phase 0.7: left swing, right stance (0.2) -> [0, 1] matches both; a zero command wants both
    # feet down (2); fallen pays nothing.
    np.testing.assert_allclose(rw.gait_contact(x, cfg), [2.0, 1.0, 2.0, 2.0, 0.0])
    np.testing.assert_array_equal(rw.gait_stance(x, cfg)[:4], [[True, False], [True, False], [False, True], [True, True]])
    with pytest.raises(ValueError, match="gait_phase"):
        rw.gait_contact(_inputs(contact=np.ones((2, 2))), cfg)


def test_gait_double_support_pays_the_substep_share_of_both_feet_down_in_the_clocks_window():
    cfg = RewardCfg()  # stance 0.55: both legs stand while the clock is in [0.0, 0.05) or [0.5, 0.55)
    walk = [1.0, 0.0, 0.0]
    sub = np.zeros((5, 4, 2))
    sub[0] = [[1, 1], [1, 1], [1, 0], [1, 0]]   # the trailing foot lifts after two of four substeps
    sub[1] = 1.0                                  # both down all step, but the clock says left swings
    sub[2] = [[1, 1], [1, 1], [1, 1], [0, 1]]   # three of four, in the window after the right touchdown
    sub[3] = 1.0                                  # a zero command: standing is not paid
    sub[4] = 1.0                                  # fallen
    x = _inputs(n=5, commands=np.array([walk, walk, walk, [0.0, 0.0, 0.0], walk]),
                gait_phase=np.array([0.52, 0.7, 0.02, 0.52, 0.52]), contact_sub=sub,
                fallen=np.array([False, False, False, False, True]))
    np.testing.assert_allclose(rw.gait_double_support(x, cfg), [0.5, 0.0, 0.75, 0.0, 0.0])
    with pytest.raises(ValueError, match="contact_sub"):
        rw.gait_double_support(_inputs(gait_phase=np.zeros(2)), cfg)
    assert rw.REWARD_GROUPS["gait_double_support"] == "R_cmd"


def test_feet_swing_height_costs_the_clearance_error_of_swinging_feet():
    cfg = RewardCfg()  # target 0.08 m
    walk = [0.5, 0.0, 0.0]
    x = _inputs(n=3, commands=np.array([walk, [0.0, 0.0, 0.0], walk]),
                contact=np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                foot_clearance=np.array([[0.0, 0.03], [0.0, 0.0], [0.08, 0.18]]),
                fallen=np.array([False, False, False]))
    # only the swinging right foot: (0.03 - 0.08)^2; a zero command costs nothing; 0 + 0.1^2.
    np.testing.assert_allclose(rw.feet_swing_height(x, cfg), [0.0025, 0.0, 0.01])
    with pytest.raises(ValueError, match="foot_clearance"):
        rw.feet_swing_height(_inputs(contact=np.ones((2, 2))), cfg)


def test_gait_terms_need_the_clock_in_the_observation():
    from sdamp.config.env_cfg import ConfigError, EnvCfg

    cfg = EnvCfg()
    cfg.rewards.weights["gait_contact"] = 0.5
    with pytest.raises(ConfigError, match="gait_contact, gait_force, gait_double_support and feet_swing_height need observations.gait_clock"):
        cfg.validate()
    cfg.observations.gait_clock = True
    cfg.validate()
    cfg.rewards.gait_stance_fraction = 1.0
    with pytest.raises(ConfigError, match=r"rewards.gait_stance_fraction: 1.0 is not in \(0, 1\)"):
        cfg.validate()


def test_gait_force_pays_the_load_on_the_foot_the_clock_wants_down():
    cfg = RewardCfg()
    walk = [0.5, 0.0, 0.0]
    w = 300.0  # m g; half of it = 150 N is a full load for one foot
    x = _inputs(n=4, commands=np.array([walk, walk, walk, [0.0, 0.0, 0.0]]),
                gait_phase=np.array([0.2, 0.2, 0.2, 0.2]),  # left stance, right swing
                foot_force=np.array([[150.0, 150.0], [300.0, 0.0], [225.0, 75.0], [150.0, 150.0]]),
                body_weight=w, fallen=np.zeros(4, bool))
    # square on both: 1 + 0; all on the left: 1 + 1; a half shift: 1 + 0.5; zero command: 1 + 1
    np.testing.assert_allclose(rw.gait_force(x, cfg), [1.0, 2.0, 1.5, 2.0])
    x.fallen = np.array([True, False, False, False])
    assert rw.gait_force(x, cfg)[0] == 0.0


@pytest.mark.parametrize("field, value, message", [
    ("rewards.tracking_sigma_lin_rel", -0.1, r"rewards\.tracking_sigma_lin_rel: -0\.1 must be a finite number >= 0"),
    ("rewards.tracking_sigma_lin_rel", math.inf, r"rewards\.tracking_sigma_lin_rel: inf must be a finite number >= 0"),
    ("resets.fallen_cache_flat_fraction", 1.5, r"resets\.fallen_cache_flat_fraction"),
])
def test_bad_sigma_and_flat_share_are_named(field, value, message):
    cfg = EnvCfg()
    section, name = field.split(".")
    setattr(getattr(cfg, section), name, value)
    with pytest.raises(ConfigError, match=message):
        cfg.validate()


def test_stance_share_falls_with_command_speed_only_when_asked():
    cfg = RewardCfg(gait_stance_fraction_fast=0.3)  # 0.55 up to 1.0 m/s, 0.3 from 2.5 m/s
    cmd = np.array([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.75, 0.0, 0.0], [0.0, -2.5, 0.0], [3.0, 0.0, 0.0]])
    # hand-derived: 1.75 m/s is halfway from 1.0 to 2.5, so 0.55 + 0.5 x (0.3 - 0.55) = 0.425
    np.testing.assert_allclose(rw.stance_fraction(cmd, cfg), [0.55, 0.55, 0.425, 0.3, 0.3])
    np.testing.assert_allclose(rw.stance_fraction(cmd, RewardCfg()), [0.55] * 5)
    # at phase 0.4 the left foot stands under a walk command (0.4 < 0.55) and swings at 3 m/s
    # (0.4 >= 0.3); the right foot (phase 0.9) swings in both: a flight phase at 3 m/s
    mask = rw.stance_mask(cmd[[0, 4]], np.array([0.4, 0.4]), rw.stance_fraction(cmd[[0, 4]], cfg))
    assert mask.tolist() == [[True, False], [False, False]]


@pytest.mark.parametrize("field, value, message", [
    ("gait_stance_fraction_fast", 1.0, r"rewards\.gait_stance_fraction_fast: 1\.0 is not in \(0, 1\)"),
    ("gait_stance_speeds_mps", (2.5, 1.0), r"rewards\.gait_stance_speeds_mps: \(2\.5, 1\.0\) is not 0 <= low < high"),
])
def test_bad_stance_schedule_is_named(field, value, message):
    cfg = EnvCfg()
    cfg.observations.gait_clock = True
    setattr(cfg.rewards, field, value)
    with pytest.raises(ConfigError, match=message):
        cfg.validate()
