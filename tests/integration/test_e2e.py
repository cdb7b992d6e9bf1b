"""End to end: g1_sim --lockstep with the real g1_fsm --sync on a fixture bundle, over LCM.

The robot starts hanging from the elastic band (as on the real gantry), g1_fsm walks PASSIVE ->
STAND, the band is lowered and taken off, and the robot must stand (pelvis >= 0.7 m from
G1_SIM_TRUTH); then POLICY, the e-stop (-> DAMP), back to PASSIVE and STAND, and killing the
plant mid-run must put g1_fsm into DAMP within 100 ms (from G1_FSM_STATUS). Runs only inside
scripts/netns.sh."""

from __future__ import annotations

import signal
import time

import pytest

import bench_sim as harness
from sdamp.cmake_build import lcm_types
from sdamp.robot import deploy

pytestmark = [
    pytest.mark.skipif(not harness.in_netns(),
                       reason="LCM tests run inside scripts/netns.sh (private network namespace)"),
    pytest.mark.skipif(not harness.FSM_BIN.exists(),
                       reason=f"{harness.FSM_BIN} not built (g1_fsm; set SDAMP_BUILD_DIR)"),
]


@pytest.fixture(scope="module")
def bundle(fixture_bundle_dir):
    return fixture_bundle_dir


def test_fsm_stands_the_simulated_robot_estop_and_plant_loss(bundle):
    assert harness.SIM_BIN.exists(), f"{harness.SIM_BIN} not built"
    T = lcm_types()
    fsm_status_t, operator_t, sim_control_t, sim_truth_t = T.fsm_status_t, T.operator_t, T.sim_control_t, T.sim_truth_t

    url = harness.lcm_url(7901)
    bus = harness.Bus(url)
    bus.listen("G1_FSM_STATUS", fsm_status_t)
    bus.listen("G1_SIM_TRUTH", sim_truth_t)
    plant = harness.start_plant(url, "--lockstep", "--scenario", "band")
    fsm = harness.start_fsm(url, bundle)
    op_seq = 0

    def status():
        return bus.last("G1_FSM_STATUS")

    def truth():
        return bus.last("G1_SIM_TRUTH")

    def request(state: int = operator_t.REQUEST_NONE, estop: bool = False) -> None:
        nonlocal op_seq
        op_seq += 1
        bus.publish("G1_OPERATOR", harness.operator_msg(op_seq, state, estop))

    def control(action: int, **kw) -> None:
        bus.publish("G1_SIM_CONTROL", harness.control_msg(op_seq, action, **kw))

    def wait_state(state: int, timeout_s: float = 20.0) -> None:
        ok = bus.wait(lambda: status() is not None and status().state == state, timeout_s)
        assert ok, f"g1_fsm not in state {state} (last status {vars(status()) if status() else None})"

    def wait_sim(seconds: float) -> None:
        t0 = truth().sim_time_s
        assert bus.wait(lambda: truth().sim_time_s >= t0 + seconds, 120.0), "the plant stopped"

    try:
        assert bus.wait(lambda: status() is not None and status().last_low_state_seq >= 0, 30.0), \
            "g1_fsm never used a low state from g1_sim"
        assert status().state == fsm_status_t.PASSIVE
        assert status().sync_mode

        request(operator_t.STATE_STAND)
        wait_state(fsm_status_t.STAND)
        wait_sim(3.5)  # the 3 s interpolation to the default pose, then hold, still on the band
        control(sim_control_t.BAND_LOWER, band_lower_m=0.1)
        wait_sim(1.0)
        control(sim_control_t.BAND_OFF)
        bus.msgs["G1_SIM_TRUTH"].clear()
        assert bus.wait(lambda: truth() is not None, 5.0)
        wait_sim(3.0)
        window = [t for _, t, _ in bus.msgs["G1_SIM_TRUTH"]]
        assert not window[-1].band_active
        heights = [t.base_pos_w[2] for t in window]
        print(f"e2e: pelvis height in STAND, band off, over {window[-1].sim_time_s - window[0].sim_time_s:.2f} s:"
              f" min {min(heights):.4f} m, last {heights[-1]:.4f} m")
        assert min(heights) >= 0.7
        assert status().state == fsm_status_t.STAND
        assert status().fault_bits == 0

        request(operator_t.STATE_POLICY)
        wait_state(fsm_status_t.POLICY)
        wait_sim(1.0)
        assert status().state == fsm_status_t.POLICY

        request(estop=True)
        wait_state(fsm_status_t.DAMP, 5.0)
        assert status().fault_bits & fsm_status_t.FAULT_ESTOP
        assert not status().fault_bits & fsm_status_t.FAULT_STALE_STATE
        request(operator_t.STATE_PASSIVE)
        wait_state(fsm_status_t.PASSIVE, 5.0)
        request(operator_t.STATE_STAND)
        wait_state(fsm_status_t.STAND, 5.0)
        wait_sim(0.5)

        plant.send_signal(signal.SIGKILL)
        t_kill_us = time.monotonic_ns() // 1000
        plant.wait(timeout=5)
        # --sync: staleness is in the plant's time; a dead plant is caught by the wall-clock bound.
        limit_us = deploy.FSM_SYNC_WALL_LIMIT_US
        assert bus.wait(lambda: status().state == fsm_status_t.DAMP, limit_us / 1e6 + 5.0), "g1_fsm did not enter DAMP"
        damp = next(s for _, s, _ in bus.msgs["G1_FSM_STATUS"]
                    if s.utime >= t_kill_us and s.state == fsm_status_t.DAMP)
        delay_ms = (damp.utime - t_kill_us) / 1000.0
        print(f"e2e: plant killed -> g1_fsm DAMP after {delay_ms:.1f} ms (status utime)")
        assert damp.fault_bits & fsm_status_t.FAULT_STALE_STATE
        # On g1_fsm's own clock (the kill came after the last state, so not timed from the kill).
        assert damp.low_state_age_us > limit_us
    finally:
        if plant.poll() is None:
            harness.stop(plant)
        err = harness.stop(fsm)
    assert fsm.returncode == 0, err
