"""sdamp: state-dependent adversarial motion priors for the Unitree G1 (29 DoF)."""
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]
ASSETS_DIR = REPO_ROOT / "assets" / "g1"
MOTIONS_DATA_DIR = REPO_ROOT / "motions" / "data"
DEFAULT_POLICY = REPO_ROOT / "policies" / "g1_paper"
"""The shipped policy `make demo`, scripts/g1_tmux.sh and the deploy docs use: the paper's recipe
(README, Decisions: "Two shipped policies, the paper's recipe the default"; which iteration it is:
its checkpoint and training_log.md)."""
