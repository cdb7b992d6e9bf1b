"""sdamp: state-dependent adversarial motion priors for the Unitree G1 (29 DoF)."""
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]
ASSETS_DIR = REPO_ROOT / "assets" / "g1"
MOTIONS_DATA_DIR = REPO_ROOT / "motions" / "data"
