"""Policy bundle: the exporter (sdamp.export), the Python validator, and the C++ loader through
sdamp_cpp agree; the generated C++ headers (motor table, deploy defaults, observation terms) equal
their generator's output."""

from __future__ import annotations

import copy
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

import make_cpp_headers
import make_fixture_bundle
from sdamp.cmake_build import cpp_module
from sdamp.export import BundleError, ObsTermSpec, g1_bundle_spec, load_bundle, write_bundle
from sdamp.export import bundle as bundle_mod
from sdamp.robot import deploy, g1

sdamp_cpp = cpp_module()

ROOT = Path(__file__).resolve().parents[2]
SUPPORTED_OPS = {"Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Relu", "Elu", "LeakyRelu", "Tanh", "Sigmoid",
                 "Identity", "Flatten", "Reshape", "Concat", "Clip", "Constant", "Squeeze", "Unsqueeze", "Neg"}
assert bundle_mod.SUPPORTED_OPERATORS == SUPPORTED_OPS


@pytest.fixture(scope="module")
def fixture_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fixture")
    assert make_fixture_bundle.main(["--out", str(out), "--seed", "3"]) == 0
    return out


def _copy_with(src: Path, dst: Path, mutate=None, onnx_bytes: bytes | None = None) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    doc = json.loads((src / "bundle.json").read_text())
    if mutate is not None:
        mutate(doc)
    (dst / "bundle.json").write_text(json.dumps(doc))
    (dst / "policy.onnx").write_bytes(onnx_bytes if onnx_bytes is not None else (src / "policy.onnx").read_bytes())
    return dst


def test_generated_headers_equal_generator_output(tmp_path):
    """cpp/common's headers of Python facts (motor table, deploy defaults, observation terms) are
    committed as tools/make_cpp_headers.py writes them; --check finds one that is not."""
    headers = make_cpp_headers.render_all()
    assert set(headers) == {"g1_motor_table.h", "g1_deploy_defaults.h", "g1_obs_terms.h"}
    for name, text in headers.items():
        assert (ROOT / "cpp" / "common" / name).read_text() == text, f"cpp/common/{name}: run tools/make_cpp_headers.py"
    assert make_cpp_headers.main(["--check"]) == 0
    table, defaults, terms = (headers[n] for n in ("g1_motor_table.h", "g1_deploy_defaults.h", "g1_obs_terms.h"))
    assert f'"{g1.JOINT_NAMES[0]}",' in table and f'"{g1.JOINT_NAMES[28]}",' in table
    assert all(f'"{n}",' in table for n in g1.FEET_BODIES)
    assert f"kFsmStaleLimitUs = {deploy.FSM_STALE_LIMIT_US};" in defaults
    assert f"kSimDtS = {deploy.SIM_DT_S!r};" in defaults and f"kFsmRateLimitVy = {deploy.FSM_RATE_LIMIT[1]!r}f;" in defaults
    assert all(f'{{"{n}", {d}}},' in terms for n, d in bundle_mod.TERM_DIMS.items())
    assert make_cpp_headers.main(["--out-dir", str(tmp_path)]) == 0
    (tmp_path / "g1_deploy_defaults.h").write_text(defaults.replace("50000", "40000"))
    assert make_cpp_headers.main(["--check", "--out-dir", str(tmp_path)]) == 1


def test_term_dims_match_the_env_registry():
    from sdamp.envs.observations import OBS_TERMS

    assert bundle_mod.TERM_DIMS == {name: term.dim for name, term in OBS_TERMS.items()}


def test_fixture_loads_in_python_and_cpp_with_exact_facts(fixture_dir):
    doc = load_bundle(fixture_dir)
    cpp = sdamp_cpp.load_bundle(str(fixture_dir))
    assert cpp["obs_dim"] == doc["observation"]["dim"] == 384
    assert cpp["joint_names"] == list(g1.JOINT_NAMES) == doc["joint_names"]
    assert cpp["motor_index"] == list(range(29))
    # Exact floats: the JSON holds the float64 values of g1.py bit for bit.
    assert doc["joints"]["kp"] == g1.KP.tolist()
    assert doc["stand"]["kp"] == g1.STAND_KP.tolist()
    assert doc["joints"]["action_scale"] == g1.ACTION_SCALE.tolist()
    assert cpp["default_pos"] == g1.DEFAULT_JOINT_POS.tolist()
    facts = bundle_mod.mjcf_joint_facts()
    assert doc["joints"]["pos_lower"] == facts["pos_lower"].tolist()
    assert doc["joints"]["effort_limit"] == g1.EFFORT_LIMIT.tolist()
    assert doc["timing"] == {"policy_dt_s": 0.02, "sim_dt_s": 0.005, "decimation": 4}
    assert [t["name"] for t in doc["observation"]["terms"]] == [
        "base_ang_vel", "projected_gravity", "velocity_commands", "joint_pos_rel", "joint_vel", "last_action"]
    assert doc["provenance"]["source"] == "fixture"
    assert doc["provenance"]["versions"]["torch"] == torch.__version__


def test_exported_graph_is_readable_by_libonnx_1_12(fixture_dir):
    model = onnx.load(str(fixture_dir / "policy.onnx"))
    assert model.ir_version <= 8
    assert [(o.domain, o.version) for o in model.opset_import] == [("", 17)]
    assert {n.op_type for n in model.graph.node} <= SUPPORTED_OPS
    assert [i.name for i in model.graph.input] == ["obs"] and [o.name for o in model.graph.output] == ["actions"]


def _random_policy(obs_dim: int, seed: int, act=torch.nn.ELU):
    torch.manual_seed(seed)
    actor = torch.nn.Sequential(torch.nn.Linear(obs_dim, 64), act(), torch.nn.Linear(64, 64), act(),
                                torch.nn.Linear(64, 29))
    norm = make_fixture_bundle.Normalizer(0.3 * torch.randn(obs_dim), 0.2 + torch.rand(obs_dim))
    return actor.eval(), norm.eval()


def _spec(history_layout="frame_major"):
    terms = [ObsTermSpec(n, s, None, 4) for n, s in make_fixture_bundle.TERMS]
    return g1_bundle_spec(name="t", source="test", terms=terms, sim_dt_s=0.005, decimation=4,
                          commands_normal=make_fixture_bundle.COMMANDS_NORMAL,
                          commands_fast=make_fixture_bundle.COMMANDS_FAST, history_layout=history_layout)


def test_export_onnx_equals_torch_on_1000_random_inputs(tmp_path):
    actor, norm = _random_policy(384, seed=11)
    out = write_bundle(tmp_path / "b", _spec(), actor, norm, seed=5)
    sess = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).standard_normal((1000, 384)).astype(np.float32) * 2.0
    with torch.no_grad():
        ref = actor(norm(torch.from_numpy(x))).numpy()
    got = np.concatenate([sess.run(["actions"], {"obs": x[i:i + 1]})[0] for i in range(1000)])
    err = np.max(np.abs(got - ref))
    print(f"export parity: max |onnxruntime - torch| = {err:.3g} over 1000 inputs (max |a| = {np.abs(ref).max():.3g})")
    assert err <= 1e-5
    assert np.abs(ref).max() > 0.5  # a meaningful comparison, not of near-zero outputs
    doc = load_bundle(out)
    assert np.allclose(sess.run(["actions"], {"obs": np.asarray(doc["selftest"]["obs"], np.float32)[None]})[0][0],
                       doc["selftest"]["actions"], atol=0, rtol=0)


def test_write_bundle_refuses_a_policy_with_the_wrong_output(tmp_path):
    actor = torch.nn.Linear(384, 12)
    with pytest.raises(BundleError, match="actions have shape"):
        write_bundle(tmp_path / "b", _spec(), actor, None)


def _set(path: str, value):
    def mutate(doc):
        node = doc
        keys = path.split("/")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        last = keys[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return mutate


def _drop_last(path: str):
    def mutate(doc):
        node = doc
        for k in path.split("/"):
            node = node[int(k)] if isinstance(node, list) else node[k]
        node.pop()
    return mutate


def _delete(parent: str, key: str):
    def mutate(doc):
        node = doc
        for k in parent.split("/") if parent else []:
            node = node[int(k)] if isinstance(node, list) else node[k]
        del node[key]
    return mutate


def _add_clock(**extra):
    """Append a gait_phase term (with ``extra`` keys, e.g. period_s) to the fixture's terms."""
    def mutate(doc):
        doc["observation"]["terms"].append({"name": "gait_phase", "dim": 2, "scale": [1.0, 1.0], "clip": None,
                                            "history_length": 4, **extra})
    return mutate


FIELD_CASES = [
    (_set("schema_version", 2), "bundle.json: schema_version: expected 1, got 2"),
    (_delete("", "robot"), "bundle.json: robot: missing"),
    (_set("joint_names/3", "knee"), 'bundle.json: joint_names[3]: "knee" is not a joint of the G1 motor table'),
    (_set("motor_index/5", 4), "bundle.json: motor_index[5]: motor 4 used twice (not a permutation)"),
    (_set("motor_index/5", 5.0), "bundle.json: motor_index[5]: expected an integer, got a number"),
    (_drop_last("joints/kp"), "bundle.json: joints.kp: expected 29 numbers, got 28"),
    (_set("joints/kd/2", -1.0), "bundle.json: joints.kd[2]: expected >= 0, got -1.0"),
    (_set("joints/effort_limit/0", 0), "bundle.json: joints.effort_limit[0]: expected > 0, got 0.0"),
    (_set("timing/decimation", 5), "bundle.json: timing.decimation: policy_dt_s"),
    (_set("action_clip", -1.0), "bundle.json: action_clip: expected > 0, got -1.0"),
    (_drop_last("stand/kd"), "bundle.json: stand.kd: expected 29 numbers, got 28"),
    (_drop_last("damping/kd"), "bundle.json: damping.kd: expected 29 numbers, got 28"),
    (_set("observation/history_layout", "x"), 'bundle.json: observation.history_layout: expected "frame_major" or "term_major", got "x"'),
    (_set("observation/terms/1/name", "gravity"), 'bundle.json: observation.terms[1].name: unknown observation term "gravity"'),
    (_set("observation/terms/3/dim", 28), 'bundle.json: observation.terms[3].dim: term "joint_pos_rel" has dim 29, got 28'),
    (_set("observation/terms/2/history_length", 3), "bundle.json: observation.terms[2].history_length: frame_major needs one history length for all terms: 3 != 4"),
    (_add_clock(), "bundle.json: observation.terms[6].period_s: missing"),
    (_add_clock(period_s=0), "bundle.json: observation.terms[6].period_s: expected > 0, got 0"),
    (_add_clock(period_s=0.8), "bundle.json: observation.dim: expected the sum of dim * history_length over terms = 392, got 384"),
    (_set("observation/terms/0/period_s", 0.8), "bundle.json: observation.terms[0].period_s: unknown field"),
    (_add_clock(period_s=0.8, period_fast_s=0.5), "bundle.json: observation.terms[6].period_speeds_mps: missing"),
    (_add_clock(period_s=0.8, period_speeds_mps=[1.0, 2.5]), "bundle.json: observation.terms[6].period_fast_s: missing"),
    (_add_clock(period_s=0.8, period_fast_s=0, period_speeds_mps=[1.0, 2.5]), "bundle.json: observation.terms[6].period_fast_s: expected > 0, got 0"),
    (_add_clock(period_s=0.8, period_fast_s=0.5, period_speeds_mps=[2.5, 1.0]), "bundle.json: observation.terms[6].period_speeds_mps: expected 0 <= low < high, got [2.5, 1.0]"),
    (_add_clock(period_s=0.8, period_fast_s=0.5, period_speeds_mps=[1.0]), "bundle.json: observation.terms[6].period_speeds_mps: expected 2 numbers, got 1"),
    (_set("observation/terms/0/period_fast_s", 0.5), "bundle.json: observation.terms[0].period_fast_s: unknown field"),
    (_set("observation/dim", 383), "bundle.json: observation.dim: expected the sum of dim * history_length over terms = 384, got 383"),
    (_set("commands/fast/vx", [3.0, -1.5]), "bundle.json: commands.fast.vx: expected [lo, hi]"),
    (_set("onnx/input_name", ""), "bundle.json: onnx.input_name: empty string"),
    (_set("onnx/output_dim", 12), "bundle.json: onnx.output_dim: expected 29, got 12"),
    (_set("onnx/sha256", "0" * 64), "bundle.json: onnx.sha256: does not match policy.onnx"),
    (_drop_last("selftest/obs"), "bundle.json: selftest.obs: expected 384 numbers, got 383"),
    (_set("provenance/extra", 1), "bundle.json: provenance.extra: unknown field"),
]


@pytest.mark.parametrize("mutate,expected", FIELD_CASES, ids=[c[1].split(":")[1].strip() for c in FIELD_CASES])
def test_python_and_cpp_loaders_name_the_same_field(fixture_dir, tmp_path, mutate, expected):
    bad = _copy_with(fixture_dir, tmp_path / "bad", mutate)
    with pytest.raises(BundleError) as py_err:
        load_bundle(bad)
    with pytest.raises(sdamp_cpp.BundleError) as cpp_err:
        sdamp_cpp.load_bundle(str(bad))
    assert str(py_err.value).startswith(expected), str(py_err.value)
    assert str(cpp_err.value).startswith(expected), str(cpp_err.value)


def test_bad_selftest_refuses_in_python_and_cpp(fixture_dir, tmp_path):
    bad = _copy_with(fixture_dir, tmp_path / "bad", lambda d: d["selftest"]["actions"].__setitem__(0, d["selftest"]["actions"][0] + 1e-3))
    with pytest.raises(BundleError, match=r"^bundle\.json: selftest\.actions: onnxruntime differs"):
        load_bundle(bad)
    sdamp_cpp.load_bundle(str(bad))  # the JSON itself is valid; the runner re-runs the selftest
    with pytest.raises(sdamp_cpp.BundleError, match=r"^bundle\.json: selftest\.actions: policy\.onnx evaluated here differs"):
        sdamp_cpp.PolicyRunner(str(bad))


def test_missing_and_corrupt_onnx_are_named(fixture_dir, tmp_path):
    missing = _copy_with(fixture_dir, tmp_path / "missing")
    (missing / "policy.onnx").unlink()
    with pytest.raises(BundleError, match=r"^policy\.onnx: cannot read file"):
        load_bundle(missing)
    with pytest.raises(sdamp_cpp.BundleError, match=r"^policy\.onnx: cannot read file"):
        sdamp_cpp.load_bundle(str(missing))
    data = (fixture_dir / "policy.onnx").read_bytes()
    truncated = data[: len(data) // 2]
    sha = sdamp_cpp.sha256_hex(truncated)
    assert sha == __import__("hashlib").sha256(truncated).hexdigest()
    bad = _copy_with(fixture_dir, tmp_path / "trunc", _set("onnx/sha256", sha), onnx_bytes=truncated)
    with pytest.raises(sdamp_cpp.BundleError, match=r"^policy\.onnx: ") as cpp_err:
        sdamp_cpp.PolicyRunner(str(bad))
    with pytest.raises(BundleError, match=r"^policy\.onnx: ") as py_err:
        load_bundle(bad)
    assert str(py_err.value).split(":")[:2] == str(cpp_err.value).split(":")[:2], (py_err.value, cpp_err.value)


def test_fixture_cli_bad_arguments_exit_2(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "make_fixture_bundle.py"), "--seed", "x"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--seed" in r.stderr


def _doc_fields() -> set[str]:
    text = (ROOT / "docs" / "bundle.md").read_text()
    table = text.split("| field | type | meaning |")[1].split("\n\n")[0]
    fields = set()
    for line in table.splitlines()[2:]:
        first = line.split("|")[1]
        fields |= {f for f in first.replace(" ", "").split(",") for f in [f.strip("`")] if f}
    return fields


def test_docs_field_table_lists_exactly_the_schema(fixture_dir):
    doc = json.loads((fixture_dir / "bundle.json").read_text())
    expected = set()
    for key, value in doc.items():
        if isinstance(value, dict) and key != "provenance":
            expected |= {f"{key}.{sub}" for sub in value}
        else:
            expected.add(key)
    assert _doc_fields() == expected


def test_docs_term_table_and_operator_list_match_the_code():
    text = (ROOT / "docs" / "bundle.md").read_text()
    terms = text.split("| name | dim | definition")[1].split("\n\n")[0].splitlines()[2:]
    documented = {row.split("|")[1].strip().strip("`"): int(row.split("|")[2]) for row in terms}
    assert documented == bundle_mod.TERM_DIMS
    assert set(sdamp_cpp.supported_operators) == SUPPORTED_OPS
    ops_sentence = text.split("operators only from ")[1].split("(")[0]
    assert {w.strip(" ,\n") for w in ops_sentence.replace("and", ",").split(",") if w.strip(" ,\n")} == SUPPORTED_OPS


def test_bundle_from_the_training_env_loads_in_cpp(tmp_path):
    """The export path of a trained policy: the env's live configs -> spec -> bundle -> C++."""
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.envs.g1_env import G1Env
    from sdamp.export import spec_from_env_info

    cfg = EnvCfg()
    cfg.sim.num_envs = 1
    env = G1Env(cfg)
    try:
        info = env.bundle_info()
    finally:
        env.close()
    spec = spec_from_env_info(info, name="env_test", source=str(tmp_path))
    actor, norm = make_fixture_bundle.make_actor(spec.obs_dim, seed=4)
    out = write_bundle(tmp_path / "b", spec, actor, norm)
    doc = load_bundle(out)
    runner = sdamp_cpp.PolicyRunner(str(out))
    assert runner.obs_dim == info["observation"]["dim"] == doc["observation"]["dim"]
    assert doc["joints"]["kp"] == info["joints"]["kp"] and doc["action_clip"] == cfg.sim.action_clip
    assert [t["scale"] for t in doc["observation"]["terms"]] == [t["scale"] for t in info["observation"]["terms"]]


def test_libonnx_1_12_accepts_our_export_and_refuses_the_dynamo_one(fixture_dir, tmp_path):
    """Why dynamo=False: Debian's libonnx 1.12 checker accepts IR 8 and refuses the IR 10 that the
    dynamo exporter writes (our evaluator parses both: protobuf skips unknown fields)."""
    assert sdamp_cpp.libonnx_check_model((fixture_dir / "policy.onnx").read_bytes()) == 8
    actor, norm = _random_policy(16, seed=0)
    module = bundle_mod._ExportModule.build(actor, norm)
    path = tmp_path / "dynamo.onnx"
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (torch.zeros(1, 16),), str(path), dynamo=True, input_names=["obs"],
                          output_names=["actions"], verbose=False, external_data=False)
    model = onnx.load(str(path))
    assert model.ir_version > 8
    with pytest.raises(RuntimeError, match="ir_version is higher than the checker's"):
        sdamp_cpp.libonnx_check_model(path.read_bytes())
    cpp = sdamp_cpp.OnnxModel(str(path), "obs", 16, "actions", 29)
    x = np.random.default_rng(0).standard_normal((50, 16)).astype(np.float32)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    ref = np.concatenate([sess.run(["actions"], {"obs": x[i:i + 1]})[0] for i in range(50)])
    assert np.max(np.abs(np.stack([cpp.run(r) for r in x]) - ref)) <= 1e-5


def test_random_tree_mutations_python_and_cpp_agree(fixture_dir, tmp_path):
    """Bounded fuzz of the JSON tree: both loaders (Python's load_bundle, C++'s loader with the
    runner's graph checks and selftest) accept or refuse the same documents, naming the same
    field; only BundleError escapes."""
    base = json.loads((fixture_dir / "bundle.json").read_text())
    onnx_bytes = (fixture_dir / "policy.onnx").read_bytes()
    rng = np.random.default_rng(2024)
    junk = [None, True, -1, 0, 29, 1e300, -0.0, "", "x", [], {}, [1, 2], 0.5, "frame_major"]
    refused = 0
    for it in range(300):
        doc = copy.deepcopy(base)
        node, parent, key = doc, None, None
        for _ in range(int(rng.integers(1, 5))):
            if isinstance(node, dict) and node:
                key = list(node)[int(rng.integers(len(node)))]
            elif isinstance(node, list) and node:
                key = int(rng.integers(len(node)))
            else:
                break
            parent, node = node, node[key]
        if parent is None:
            continue
        parent[key] = junk[int(rng.integers(len(junk)))]
        d = tmp_path / f"m{it}"
        d.mkdir()
        (d / "bundle.json").write_text(json.dumps(doc))
        (d / "policy.onnx").write_bytes(onnx_bytes)
        py_msg = cpp_msg = None
        try:
            load_bundle(d)
        except BundleError as e:
            py_msg = str(e)
        try:
            sdamp_cpp.PolicyRunner(str(d))  # the C++ loader, then its graph checks and selftest
        except sdamp_cpp.BundleError as e:
            cpp_msg = str(e)
        assert (py_msg is None) == (cpp_msg is None), (py_msg, cpp_msg)
        if py_msg is not None:
            refused += 1
            assert py_msg.split(":")[:2] == cpp_msg.split(":")[:2], (py_msg, cpp_msg)
        shutil.rmtree(d)
    assert refused > 200


def test_fixture_is_deterministic_in_its_seed(fixture_dir, tmp_path):
    assert make_fixture_bundle.main(["--out", str(tmp_path / "again"), "--seed", "3"]) == 0
    assert (tmp_path / "again" / "policy.onnx").read_bytes() == (fixture_dir / "policy.onnx").read_bytes()
    a = json.loads((tmp_path / "again" / "bundle.json").read_text())
    b = json.loads((fixture_dir / "bundle.json").read_text())
    assert a["selftest"] == b["selftest"] and a["onnx"]["sha256"] == b["onnx"]["sha256"]


def test_committed_policy_loads_and_passes_its_selftest_in_python_and_cpp():
    """The committed bundle in policies/g1_unified (docs/bundle.md) loads in both loaders,
    onnxruntime and the C++ runner reproduce its selftest actions, and it carries the gait clock
    with the speed-dependent period it was trained with, which the C++ loader reads alike. The
    oracle for the period is the folder's env_cfg.json, the recipe the bundle was exported from,
    so the test holds for whatever values a ship brings."""
    folder = ROOT / "policies" / "g1_unified"
    if not (folder / "bundle.json").is_file():
        pytest.skip(f"no {folder}/bundle.json")
    doc = load_bundle(folder)  # runs the selftest in onnxruntime
    runner = sdamp_cpp.PolicyRunner(str(folder))  # the C++ selftest runs in the constructor
    terms = [t["name"] for t in doc["observation"]["terms"]]
    assert terms[-1] == "gait_phase" and doc["observation"]["terms"][-1]["period_s"] == 0.8
    assert doc["observation"]["dim"] == 392
    assert runner is not None
    trained = json.loads((folder / "env_cfg.json").read_text())["observations"]
    want = {"period_s": trained["gait_period_s"], "period_fast_s": trained["gait_period_fast_s"],
            "period_speeds_mps": list(trained["gait_period_speeds_mps"])}
    assert want["period_fast_s"] is not None and want["period_fast_s"] < want["period_s"]   # it speeds up
    clock = doc["observation"]["terms"][-1]
    assert {k: clock[k] for k in want} == want
    cpp_clock = sdamp_cpp.load_bundle(str(folder))["terms"][-1]
    assert {k: cpp_clock[k] for k in want} == want


# --- The bundle's files and its ONNX graph: both loaders, the same rules and the same message. ---

def _text_with(fixture_dir: Path, dst: Path, path: str, token: str) -> None:
    """The fixture's bundle.json with the number at ``path`` written as the raw token (NaN, 1e999)."""
    marker = 123456.75
    _copy_with(fixture_dir, dst, _set(path, marker))
    text = (dst / "bundle.json").read_text()
    assert text.count(repr(marker)) == 1
    (dst / "bundle.json").write_text(text.replace(repr(marker), token))


def _with_graph(fixture_dir: Path, dst: Path, build) -> None:
    """The fixture with policy.onnx replaced by the graph ``build(obs_dim)`` (onnx.helper) and
    onnx.sha256 updated: valid JSON, a graph the C++ evaluator must refuse."""
    from onnx import helper

    dim = json.loads((fixture_dir / "bundle.json").read_text())["observation"]["dim"]
    graph = build(dim, helper)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
    data = model.SerializeToString()
    _copy_with(fixture_dir, dst, _set("onnx/sha256", __import__("hashlib").sha256(data).hexdigest()), onnx_bytes=data)


def _gemm_graph(in_dim: int, out_dim: int, in_name: str = "obs"):
    def build(dim, helper):
        w = helper.make_tensor("W", onnx.TensorProto.FLOAT, [in_dim, out_dim], [0.01] * (in_dim * out_dim))
        node = helper.make_node("Gemm", [in_name, "W"], ["actions"])
        return helper.make_graph([node], "g", [helper.make_tensor_value_info(in_name, onnx.TensorProto.FLOAT, [1, in_dim])],
                                 [helper.make_tensor_value_info("actions", onnx.TensorProto.FLOAT, [1, "n"])], [w])
    return build


def _conv_graph(dim, helper):
    w = helper.make_tensor("W", onnx.TensorProto.FLOAT, [29, 1, 1], [0.5] * 29)
    node = helper.make_node("Conv", ["obs", "W"], ["actions"])
    return helper.make_graph([node], "g", [helper.make_tensor_value_info("obs", onnx.TensorProto.FLOAT, [1, dim])],
                             [helper.make_tensor_value_info("actions", onnx.TensorProto.FLOAT, [1, 29])], [w])


def _fifo(fixture_dir, dst):
    _copy_with(fixture_dir, dst)
    (dst / "policy.onnx").unlink()
    os.mkfifo(dst / "policy.onnx")


def _link_onnx_to(target):
    def setup(fixture_dir, dst):
        _copy_with(fixture_dir, dst)
        (dst / "policy.onnx").unlink()
        (dst / "policy.onnx").symlink_to(target(dst))
    return setup


def _outside_copy(dst: Path) -> Path:
    other = dst.parent / (dst.name + "_outside")
    other.mkdir()
    shutil.copy(dst.parent / "src_onnx", other / "policy.onnx")
    return other / "policy.onnx"


def _json_outside(fixture_dir, dst):
    _copy_with(fixture_dir, dst)
    other = dst.parent / (dst.name + "_outside")
    other.mkdir()
    (dst / "bundle.json").rename(other / "bundle.json")
    (dst / "bundle.json").symlink_to(other / "bundle.json")


def _grow(name: str, size: int):
    def setup(fixture_dir, dst):
        _copy_with(fixture_dir, dst)
        os.truncate(dst / name, size)  # sparse: no disk space
    return setup


def _deep(fixture_dir, dst):
    _copy_with(fixture_dir, dst)
    text = (dst / "bundle.json").read_text().rstrip()
    assert text.endswith("}")
    (dst / "bundle.json").write_text(text[:-1] + ', "deep": ' + "[" * 100_000 + "]" * 100_000 + "}")


JSON_MAX, ONNX_MAX = deploy.BUNDLE_JSON_MAX_BYTES, deploy.BUNDLE_ONNX_MAX_BYTES
FILE_CASES = [
    # (id, setup(fixture_dir, dst), expected message prefix, the C++ entry that must refuse it)
    ("onnx_fifo", _fifo, "policy.onnx: not a regular file (a FIFO)", "load"),
    ("onnx_link_dev_zero", _link_onnx_to(lambda d: Path("/dev/zero")),
     "policy.onnx: resolves to /dev/zero, outside the bundle directory", "load"),
    ("onnx_link_outside", _link_onnx_to(_outside_copy), "policy.onnx: resolves to ", "load"),
    ("onnx_link_inside", _link_onnx_to(lambda d: (shutil.copy(d / ".." / "src_onnx", d / "real.onnx"), "real.onnx")[1]),
     None, "load"),
    ("json_link_outside", _json_outside, "bundle.json: resolves to ", "load"),
    ("json_too_big", _grow("bundle.json", JSON_MAX + 1),
     f"bundle.json: {JSON_MAX + 1} bytes is more than the limit of {JSON_MAX} bytes", "load"),
    ("onnx_too_big", _grow("policy.onnx", ONNX_MAX + 1),
     f"policy.onnx: {ONNX_MAX + 1} bytes is more than the limit of {ONNX_MAX} bytes", "load"),
    ("kp_nan", lambda f, d: _text_with(f, d, "joints/kp/3", "NaN"), "bundle.json: joints.kp[3]: not finite", "load"),
    ("kd_1e999", lambda f, d: _text_with(f, d, "joints/kd/0", "1e999"), "bundle.json: joints.kd[0]: not finite", "load"),
    ("obs_minus_infinity", lambda f, d: _text_with(f, d, "selftest/obs/5", "-Infinity"),
     "bundle.json: selftest.obs[5]: not finite", "load"),
    ("json_100k_deep", _deep, "bundle.json: (top level): arrays and objects nested deeper than "
     f"{deploy.BUNDLE_JSON_MAX_DEPTH} levels", "load"),
    ("conv_graph", lambda f, d: _with_graph(f, d, _conv_graph), "policy.onnx: node 0 (Conv): unsupported operator Conv",
     "runner"),
    ("input_dim", lambda f, d: _with_graph(f, d, _gemm_graph(383, 29)), "policy.onnx: input 'obs' has dim 383, expected 384",
     "runner"),
    ("input_name", lambda f, d: _with_graph(f, d, _gemm_graph(384, 29, "x")), "policy.onnx: input name is 'x', expected 'obs'",
     "runner"),
    ("output_dim", lambda f, d: _with_graph(f, d, _gemm_graph(384, 28)),
     "policy.onnx: output 'actions' has shape [1, 28], expected 29 values", "runner"),
]


@pytest.mark.parametrize("setup,expected,cpp_entry", [c[1:] for c in FILE_CASES], ids=[c[0] for c in FILE_CASES])
def test_python_and_cpp_loaders_apply_the_same_file_and_graph_rules(fixture_dir, tmp_path, setup, expected, cpp_entry):
    """Every case in both loaders: the same BundleError (never a hang, a raw exception or a
    parser's line and column), named by file and field; a symlink inside the directory is fine."""
    import signal

    shutil.copy(fixture_dir / "policy.onnx", tmp_path / "src_onnx")
    bad = tmp_path / "bad"
    setup(fixture_dir, bad)
    cpp_load = sdamp_cpp.load_bundle if cpp_entry == "load" else sdamp_cpp.PolicyRunner
    old = signal.signal(signal.SIGALRM, lambda *_: (_ for _ in ()).throw(TimeoutError("a loader blocked")))
    signal.alarm(60)
    try:
        if expected is None:
            load_bundle(bad)
            sdamp_cpp.PolicyRunner(str(bad))
            return
        with pytest.raises(BundleError) as py_err:
            load_bundle(bad)
        with pytest.raises(sdamp_cpp.BundleError) as cpp_err:
            cpp_load(str(bad))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert str(py_err.value).startswith(expected), str(py_err.value)
    assert str(cpp_err.value).startswith(expected), str(cpp_err.value)
    assert str(py_err.value).split(":")[:2] == str(cpp_err.value).split(":")[:2]
    if "resolves to" in expected:
        assert "outside the bundle directory" in str(py_err.value) and "outside the bundle directory" in str(cpp_err.value)


def test_the_paper_policy_loads_in_both_loaders_with_the_papers_clock_free_observation():
    """policies/g1_paper (issue 30): its bundle loads in Python and C++ (both selftests run), its
    observation is the paper's 96 x 4 with no gait clock, the terms the env's paper layout names."""
    folder = ROOT / "policies" / "g1_paper"
    if not (folder / "bundle.json").is_file():
        pytest.skip(f"no {folder}/bundle.json")
    doc = load_bundle(folder)
    assert sdamp_cpp.PolicyRunner(str(folder)) is not None
    assert doc["name"] == "g1_paper" and doc["observation"]["dim"] == 384
    terms = [t["name"] for t in doc["observation"]["terms"]]
    assert "gait_phase" not in terms
    trained = json.loads((folder / "env_cfg.json").read_text())["observations"]
    assert terms == [t["name"] for t in trained["terms"]] and trained["gait_clock"] is False
    # The paper's frame: angular velocity, projected gravity, command, joint positions, joint
    # velocities, last action: 3 + 3 + 3 + 29 + 29 + 29 = 96, four frames.
    assert terms == ["base_ang_vel", "projected_gravity", "velocity_commands", "joint_pos_rel", "joint_vel", "last_action"]
    assert [t["dim"] for t in doc["observation"]["terms"]] == [3, 3, 3, 29, 29, 29]
    assert [t["name"] for t in sdamp_cpp.load_bundle(str(folder))["terms"]] == terms
