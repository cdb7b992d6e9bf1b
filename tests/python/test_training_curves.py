"""tools/training_curves.py: where the per-segment table of the training log puts its boundaries."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("training_curves", ROOT / "tools" / "training_curves.py")
training_curves = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(training_curves)


def _change(it: int, **sets) -> dict:
    return {"from_checkpoint": f"model_{it}.pt", "set": sets}


def test_segments_split_at_each_change_and_fold_a_restart_at_the_same_iteration():
    records = [{"iteration": i} for i in range(1, 301)]
    changes = [_change(100, a=1), _change(200, b=2), _change(200, c=3)]
    assert training_curves.segments(records, changes) == [
        (1, 100, {}), (101, 200, {"a": 1}), (201, 300, {"b": 2, "c": 3})]


def test_a_resume_from_an_older_checkpoint_drops_the_abandoned_branch():
    # A branch from a checkpoint ran on with a stance share left over, a second start ran from the
    # branch's last checkpoint, both were moved away and training resumed from the first
    # checkpoint. That resume cut progress.jsonl back to it, so the records after it form two
    # segments, not a stray row for the branch; the abandoned sets persist in train_cfg.json, so
    # they stay in the union of the segment that replaced them, under its own values (each row
    # lists its start's --set).
    records = [{"iteration": i} for i in range(16701, 17101)]
    changes = [_change(16403, w=4.0), _change(16750, stance=0.6), _change(16764, stance=0.6, back=0.15),
               _change(16750, stance=0.55, back=0.15), _change(17014, top=0.4)]
    assert training_curves.segments(records, changes) == [
        (1, 16403, {}), (16404, 16750, {"w": 4.0}), (16751, 17014, {"stance": 0.55, "back": 0.15}),
        (17015, 17100, {"top": 0.4})]
