"""Times the C++ policy runner against onnxruntime on the same bundle, one observation at a time.

Rows (µs per call, median of --repeats runs of --iters calls):
  cpp_bench     g1_policy_bench: PolicyRunner::Run in a C++ loop (no Python in the timing)
  cpp_pybind    sdamp_cpp.PolicyRunner.run from Python (adds pybind11 call + numpy conversion)
  onnxruntime   InferenceSession.run, intra/inter-op threads = 1, input [1, obs_dim]
The last line is the ratio onnxruntime / cpp_bench.

Usage: python tools/bench_policy.py [--bundle DIR] [--iters N] [--repeats R] [--build-dir DIR]
Without --bundle it writes a fixture bundle (tools/make_fixture_bundle.py) to a temp dir.
Exit status 2 on a bad bundle or a missing build.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _median_us(fn, iters: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(iters)
        times.append((time.perf_counter() - t0) / iters * 1e6)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="C++ policy runner vs onnxruntime, µs per call.")
    parser.add_argument("--bundle", type=Path, help="bundle directory (default: a fresh fixture bundle)")
    parser.add_argument("--iters", type=int, default=20000, help="calls per timing run")
    parser.add_argument("--repeats", type=int, default=5, help="timing runs (the median is reported)")
    parser.add_argument("--build-dir", type=Path, default=None,
                        help="CMake build folder with cpp/policy/g1_policy_bench and cpp/python/sdamp_cpp "
                             "(default $SDAMP_BUILD_DIR or build/)")
    args = parser.parse_args(argv)
    if args.iters < 1 or args.repeats < 1:
        parser.error("--iters and --repeats must be >= 1")

    from sdamp import cmake_build

    build_dir = cmake_build.build_dir(args.build_dir)
    bench_bin = build_dir / "cpp" / "policy" / "g1_policy_bench"
    try:
        sdamp_cpp = cmake_build.cpp_module(build_dir)
    except ImportError as e:
        print(f"bench_policy: {e}", file=sys.stderr)
        return 2
    if not bench_bin.exists():
        print(f"bench_policy: {bench_bin} missing; build target g1_policy_bench", file=sys.stderr)
        return 2
    import numpy as np
    import onnxruntime as ort

    tmp = None
    bundle = args.bundle
    if bundle is None:
        import make_fixture_bundle  # tools/, this script's folder

        tmp = tempfile.TemporaryDirectory(prefix="bench_bundle_")
        bundle = Path(tmp.name)
        make_fixture_bundle.main(["--out", str(bundle)])
    try:
        runner = sdamp_cpp.PolicyRunner(str(bundle))
        doc = sdamp_cpp.load_bundle(str(bundle))
    except sdamp_cpp.BundleError as e:
        print(f"bench_policy: {e}", file=sys.stderr)
        return 2

    obs_dim = runner.obs_dim
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((64, obs_dim)).astype(np.float32)

    r = subprocess.run([str(bench_bin), str(bundle), "--iters", str(args.iters)], capture_output=True, text=True)
    if r.returncode != 0:
        print(f"bench_policy: g1_policy_bench failed: {r.stderr.strip()}", file=sys.stderr)
        return 2
    cpp_runs = [json.loads(r.stdout)]
    for _ in range(args.repeats - 1):
        out = subprocess.run([str(bench_bin), str(bundle), "--iters", str(args.iters)], capture_output=True,
                             text=True, check=True).stdout
        cpp_runs.append(json.loads(out))
    cpp_us = statistics.median(x["runner_us"] for x in cpp_runs)
    builder_us = statistics.median(x["builder_us"] for x in cpp_runs)

    def run_pybind(n):
        for i in range(n):
            runner.run(obs[i & 63])

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    sess = ort.InferenceSession(doc["onnx_path"], sess_options=opts, providers=["CPUExecutionProvider"])
    rows = [obs[i:i + 1] for i in range(64)]
    out_names = ["actions"]

    def run_ort(n):
        for i in range(n):
            sess.run(out_names, {"obs": rows[i & 63]})

    run_pybind(1000)
    run_ort(1000)
    pybind_us = _median_us(run_pybind, args.iters, args.repeats)
    ort_us = _median_us(run_ort, args.iters, args.repeats)

    print(f"bundle: {bundle} (obs_dim {obs_dim}), {args.iters} calls x {args.repeats} runs, median")
    print(f"cpp_bench   (C++ loop, PolicyRunner::Run)      {cpp_us:8.3f} us/call")
    print(f"cpp_builder (C++ loop, ObservationBuilder)     {builder_us:8.3f} us/call")
    print(f"cpp_pybind  (sdamp_cpp.PolicyRunner.run)       {pybind_us:8.3f} us/call")
    print(f"onnxruntime (Python, 1 thread, [1, {obs_dim}])     {ort_us:8.3f} us/call")
    print(f"ratio onnxruntime / cpp_bench: {ort_us / cpp_us:.2f}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
