"""Evaluation of an exported policy bundle: metrics as pure functions on recorded rollouts
(``metrics``), the scenario suites (``suites``), two backends that produce rollouts (``backend_python``:
onnxruntime in a MuJoCo loop; ``backend_cpp``: g1_sim + g1_fsm over LCM), and the report
(``report``: metrics.json, report.md, PNG plots). See docs/eval.md."""
