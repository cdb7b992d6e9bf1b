"""The C++ policy path through sdamp_cpp: the Eigen ONNX evaluator against onnxruntime, and the
observation builder against hand-derived vectors."""

from __future__ import annotations

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from onnx import TensorProto, helper, numpy_helper

import make_fixture_bundle
from sdamp.cmake_build import build_dir, cpp_module
from sdamp.export import ObsTermSpec, g1_bundle_spec, load_bundle, write_bundle
from sdamp.robot import g1

sdamp_cpp = cpp_module()

N_PARITY = 1000


def _ort(path) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])


def _inputs(dim: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((N_PARITY, dim)) * rng.uniform(0.1, 5.0, (N_PARITY, 1))).astype(np.float32)


def _spec(history_layout="frame_major", history=4):
    terms = [ObsTermSpec(n, s, None, history) for n, s in make_fixture_bundle.TERMS]
    return g1_bundle_spec(name="t", source="test", terms=terms, sim_dt_s=0.005, decimation=4,
                          commands_normal=make_fixture_bundle.COMMANDS_NORMAL,
                          commands_fast=make_fixture_bundle.COMMANDS_FAST, history_layout=history_layout)


class _Mixed(torch.nn.Module):
    """Every activation the exporter can emit for an MLP, a clamp and a concat/flatten."""

    def __init__(self, obs_dim):
        super().__init__()
        self.a = torch.nn.Linear(obs_dim, 48)
        self.b = torch.nn.Linear(48, 48)
        self.c = torch.nn.Linear(96, 29)

    def forward(self, x):
        h = torch.tanh(self.a(x))
        h2 = torch.nn.functional.leaky_relu(self.b(h), 0.1) + torch.sigmoid(h) - torch.relu(-h)
        z = torch.cat([h2, torch.clamp(h, -0.5, 0.5)], dim=-1)
        return self.c(torch.flatten(z, 1)) * 2.0


@pytest.fixture(scope="module")
def bundles(tmp_path_factory):
    """Bundles written by sdamp.export: the fixture, a full-gain ELU MLP, and a mixed-op net."""
    root = tmp_path_factory.mktemp("bundles")
    out = {}
    assert make_fixture_bundle.main(["--out", str(root / "fixture")]) == 0
    out["fixture"] = root / "fixture"
    torch.manual_seed(1)
    actor, norm = make_fixture_bundle.make_actor(384, seed=1)
    with torch.no_grad():
        actor[-1].weight.mul_(100.0)  # undo the fixture's 0.01 gain: outputs of order 1
        actor[-1].bias.normal_()
    out["elu_full_gain"] = write_bundle(root / "elu", _spec(), actor, norm, seed=2)
    torch.manual_seed(2)
    out["mixed_ops"] = write_bundle(root / "mixed", _spec(), _Mixed(384).eval(), None, seed=3)
    return out


@pytest.mark.parametrize("name", ["fixture", "elu_full_gain", "mixed_ops"])
def test_cpp_runner_equals_onnxruntime_on_1000_random_inputs(bundles, name):
    path = bundles[name]
    runner = sdamp_cpp.PolicyRunner(str(path))
    assert runner.obs_dim == 384 and runner.action_dim == 29
    assert runner.selftest_max_error <= 1e-5
    x = _inputs(384, seed=7)
    sess = _ort(path / "policy.onnx")
    ref = np.concatenate([sess.run(["actions"], {"obs": x[i:i + 1]})[0] for i in range(N_PARITY)])
    got = runner.run_batch(x)
    err = float(np.max(np.abs(got - ref)))
    ops = [n.op_type for n in onnx.load(str(path / "policy.onnx")).graph.node]
    print(f"{name}: max |C++ - onnxruntime| = {err:.3g} over {N_PARITY} inputs, max |a| = {np.abs(ref).max():.3g}, ops {ops}")
    assert err <= 1e-5
    np.testing.assert_array_equal(runner.run(x[0]), got[0])


def _save(tmp_path, nodes, inits, in_dim, out_dim, opset=17, name="m"):
    graph = helper.make_graph(
        nodes, name,
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", in_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [1, out_dim])],
        initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    p = tmp_path / f"{name}.onnx"
    onnx.save(model, str(p))
    return p


def _f32(name, a):
    return numpy_helper.from_array(np.asarray(a, dtype=np.float32), name)


def _i64(name, a):
    return numpy_helper.from_array(np.asarray(a, dtype=np.int64), name)


def _handmade_graphs(tmp_path):
    rng = np.random.default_rng(0)
    g = []
    # MatMul + broadcast Add/Sub/Mul/Div + every activation (opset 13 Squeeze/Unsqueeze with axes inputs).
    g.append(("matmul_ops", _save(tmp_path, [
        helper.make_node("MatMul", ["obs", "W"], ["h"]),
        helper.make_node("Add", ["h", "b"], ["h1"]),
        helper.make_node("Mul", ["h1", "s"], ["h2"]),
        helper.make_node("Div", ["h2", "d"], ["h3"]),
        helper.make_node("Sub", ["h3", "c"], ["h4"]),
        helper.make_node("Elu", ["h4"], ["e"], alpha=0.7),
        helper.make_node("LeakyRelu", ["e"], ["l"], alpha=0.05),
        helper.make_node("Sigmoid", ["l"], ["sg"]),
        helper.make_node("Tanh", ["h4"], ["t"]),
        helper.make_node("Neg", ["h4"], ["n"]),
        helper.make_node("Relu", ["n"], ["r"]),
        helper.make_node("Add", ["sg", "t"], ["u"]),
        helper.make_node("Sub", ["u", "r"], ["v"]),
        helper.make_node("Unsqueeze", ["v", "ax0"], ["v3"]),
        helper.make_node("Squeeze", ["v3", "ax0"], ["v2"]),
        helper.make_node("Identity", ["v2"], ["actions"]),
    ], [_f32("W", 0.1 * rng.standard_normal((20, 29))), _f32("b", rng.standard_normal(29)), _f32("s", 1.5),
        _f32("d", rng.uniform(0.5, 2.0, (1, 29))), _f32("c", rng.standard_normal((1, 1))), _i64("ax0", [0])],
        20, 29, opset=13, name="matmul_ops")))
    # Constant, Reshape with 0 and -1, Flatten, Concat, Clip with inputs, Gemm transA.
    g.append(("shape_ops", _save(tmp_path, [
        helper.make_node("Constant", [], ["shape"], value=numpy_helper.from_array(np.array([0, 4, -1], np.int64))),
        helper.make_node("Reshape", ["obs", "shape"], ["r"]),  # [1, 4, 5]
        helper.make_node("Flatten", ["r"], ["f"], axis=2),  # [4, 5]
        helper.make_node("Gemm", ["f", "B"], ["g"], transA=1, alpha=0.5),  # [5, 4]^T... A^T [5,4] x B [4, 3] = [5, 3]
        helper.make_node("Flatten", ["g"], ["gf"], axis=0),  # [1, 15]
        helper.make_node("Constant", [], ["k"], value_floats=[1.0, 2.0]),
        helper.make_node("Unsqueeze", ["k", "ax0"], ["k2"]),  # [1, 2]
        helper.make_node("Concat", ["gf", "k2", "obs"], ["cat"], axis=1),  # [1, 37]
        helper.make_node("Clip", ["cat", "lo", "hi"], ["cl"]),
        helper.make_node("Gemm", ["cl", "W2", "b2"], ["actions"], transB=1, beta=2.0),
    ], [_f32("B", rng.standard_normal((4, 3))), _f32("lo", -1.0), _f32("hi", 1.2), _i64("ax0", [0]),
        _f32("W2", rng.standard_normal((29, 37))), _f32("b2", rng.standard_normal((1, 29)))],
        20, 29, opset=17, name="shape_ops")))
    return g


def test_every_supported_operator_matches_onnxruntime(tmp_path):
    for name, path in _handmade_graphs(tmp_path):
        model = sdamp_cpp.OnnxModel(str(path), "obs", 20, "actions", 29)
        sess = _ort(path)
        x = _inputs(20, seed=3)[:200]
        ref = np.concatenate([sess.run(["actions"], {"obs": x[i:i + 1]})[0].reshape(1, 29) for i in range(len(x))])
        got = np.stack([model.run(x[i]) for i in range(len(x))])
        err = float(np.max(np.abs(got - ref)))
        print(f"{name}: ops {model.op_types}, max err {err:.3g}")
        assert err <= 1e-5, name


def test_unsupported_operator_is_rejected_naming_it(tmp_path):
    p = _save(tmp_path, [helper.make_node("Softmax", ["obs"], ["actions"], axis=-1)], [], 29, 29)
    with pytest.raises(sdamp_cpp.BundleError, match=r"^m\.onnx: node 0 \(Softmax\): unsupported operator Softmax$"):
        sdamp_cpp.OnnxModel(str(p), "obs", 29, "actions", 29)


def _hand_state():
    """A hand-built robot state (motor order) and the frame docs/bundle.md derives from it with
    the fixture's scales (0.25, 1, (2, 2, 0.25), 1, 0.05, 1) and no clips."""
    q = np.asarray(g1.DEFAULT_JOINT_POS, np.float32) + 0.01 * np.arange(29, dtype=np.float32)
    dq = np.linspace(-3.0, 3.0, 29, dtype=np.float32)
    half = np.float32(np.sqrt(0.5))
    quat = np.array([half, 0.0, half, 0.0], np.float32)  # pitched 90 deg nose down: gravity along body +x
    gyro = np.array([0.4, -0.8, 1.2], np.float32)
    cmd = np.array([0.5, -0.25, 0.8], np.float32)
    last = np.linspace(-1.0, 1.0, 29, dtype=np.float32)
    frame = np.concatenate([
        [0.1, -0.2, 0.3],                    # 0.25 * gyro
        [1.0, 0.0, 0.0],                     # projected gravity
        [1.0, -0.5, 0.2],                    # (2, 2, 0.25) * cmd
        0.01 * np.arange(29),                # q - default
        0.05 * np.linspace(-3.0, 3.0, 29),   # 0.05 * dq
        np.linspace(-1.0, 1.0, 29),          # last action
    ])
    return (q, dq, quat, gyro, cmd, last), frame


def test_builder_gives_the_hand_derived_384_vector(bundles):
    builder = sdamp_cpp.ObservationBuilder(str(bundles["fixture"]))
    assert builder.dim == 384 and builder.frame_dim == 96
    args, frame = _hand_state()
    builder.reset()
    obs = builder.build(*args)
    np.testing.assert_allclose(obs, np.tile(frame, 4), rtol=0, atol=1e-6)
    np.testing.assert_allclose(builder.frame(*args), frame, rtol=0, atol=1e-6)
    # The next tick shifts the history: oldest first, the new frame last.
    q, dq, quat, gyro, cmd, last = args
    obs2 = builder.build(q, dq, quat, gyro, np.zeros(3, np.float32), None)
    frame2 = frame.copy()
    frame2[6:9] = 0.0
    frame2[67:96] = 0.0
    np.testing.assert_allclose(obs2, np.concatenate([frame, frame, frame, frame2]), rtol=0, atol=1e-6)


def test_builder_term_major_layout(tmp_path):
    spec = _spec(history_layout="term_major", history=2)
    actor, norm = make_fixture_bundle.make_actor(spec.obs_dim, seed=0)
    path = write_bundle(tmp_path / "tm", spec, actor, norm)
    builder = sdamp_cpp.ObservationBuilder(str(path))
    assert builder.dim == 192
    args, frame = _hand_state()
    builder.reset()
    builder.build(*args)
    q, dq, quat, gyro, cmd, last = args
    obs = builder.build(q, dq, quat, gyro * 2.0, cmd, last)
    frame2 = frame.copy()
    frame2[0:3] *= 2.0
    # term_major: each term's two frames contiguous, oldest first.
    expected, off = [], 0
    for dim in (3, 3, 3, 29, 29, 29):
        expected += [frame[off:off + dim], frame2[off:off + dim]]
        off += dim
    np.testing.assert_allclose(obs, np.concatenate(expected), rtol=0, atol=1e-6)


def test_builder_rejects_wrong_sizes(bundles):
    builder = sdamp_cpp.ObservationBuilder(str(bundles["fixture"]))
    args, _ = _hand_state()
    with pytest.raises(ValueError, match="q: expected 29 float32 values, got 28"):
        builder.build(args[0][:28], *args[1:])


def test_fixture_action_on_the_standing_observation_is_small(bundles):
    builder = sdamp_cpp.ObservationBuilder(str(bundles["fixture"]))
    runner = sdamp_cpp.PolicyRunner(str(bundles["fixture"]))
    q = np.asarray(g1.DEFAULT_JOINT_POS, np.float32)
    z = np.zeros(29, np.float32)
    obs = builder.build(q, z, np.array([1, 0, 0, 0], np.float32), np.zeros(3, np.float32), np.zeros(3, np.float32), None)
    assert obs[3:6].tolist() == [0.0, 0.0, -1.0]
    a = runner.run(obs)
    doc = load_bundle(bundles["fixture"])
    dq_des = np.abs(a * np.asarray(doc["joints"]["action_scale"]))
    print(f"fixture standing action: max |a| = {np.abs(a).max():.3g}, max |q_des - default| = {dq_des.max():.3g} rad")
    assert np.abs(a).max() < 0.05


def test_bench_binary_exits_2_naming_the_bad_field(bundles, tmp_path):
    """g1_policy_bench turns a BundleError into exit status 2 (as g1_fsm does)."""
    import json
    import shutil
    import subprocess

    binary = build_dir() / "cpp" / "policy" / "g1_policy_bench"
    bad = tmp_path / "bad"
    shutil.copytree(bundles["fixture"], bad)
    doc = json.loads((bad / "bundle.json").read_text())
    doc["joints"]["kp"] = doc["joints"]["kp"][:28]
    (bad / "bundle.json").write_text(json.dumps(doc))
    r = subprocess.run([str(binary), str(bad), "--iters", "10"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "bundle.json: joints.kp: expected 29 numbers, got 28" in r.stderr
    ok = subprocess.run([str(binary), str(bundles["fixture"]), "--iters", "10"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and json.loads(ok.stdout)["iters"] == 10
