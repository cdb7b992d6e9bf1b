"""LAFAN1-G1 reference motions: fetch, load and validate the CSV clips, resample them to the policy
rate in MuJoCo's state layout, and compute the AMP discriminator features shared with the env.

Main entry points: ``MotionLibrary`` (library.py), ``amp_features`` / ``FEATURE_LAYOUT`` /
``key_body_pos_b`` (features.py), ``load_csv`` / ``MotionFormatError`` (loader.py).
"""

from sdamp.motions.dataset import CLIP_NAMES, CLIP_SHA256, DATASET_URL, RECOVERY_CLIP, RUN_CLIP, SOURCE_FPS, WALK_CLIP
from sdamp.motions.features import (FEATURE_DIM, FEATURE_LAYOUT, FEATURE_NAMES, GATE_THRESHOLD, GRAVITY_Z_INDEX,
                                    KEY_BODIES, amp_features, feature_names, gate_signal, key_body_ids, key_body_pos_b,
                                    key_body_pos_b_from_data, key_body_pos_b_from_xpos, lift_features, projected_gravity)
from sdamp.motions.library import ClipData, MotionLibrary, load_clip, StateBatch, TransitionBatch, default_data_dir
from sdamp.motions.loader import MotionFormatError, SourceClip, load_csv
from sdamp.motions.model import ModelError, load_model, model_info
from sdamp.motions.resample import POLICY_RATE_HZ, Motion, finite_difference_qvel, resample, to_motion

__all__ = [
    "CLIP_NAMES", "CLIP_SHA256", "DATASET_URL", "RECOVERY_CLIP", "RUN_CLIP", "SOURCE_FPS", "WALK_CLIP",
    "FEATURE_DIM", "FEATURE_LAYOUT", "FEATURE_NAMES", "GATE_THRESHOLD", "GRAVITY_Z_INDEX", "KEY_BODIES",
    "amp_features", "feature_names", "gate_signal", "key_body_ids", "key_body_pos_b", "key_body_pos_b_from_data",
    "key_body_pos_b_from_xpos", "lift_features",
    "projected_gravity", "ClipData", "MotionLibrary", "load_clip", "StateBatch", "TransitionBatch", "default_data_dir",
    "MotionFormatError", "SourceClip", "load_csv", "ModelError", "load_model", "model_info",
    "POLICY_RATE_HZ", "Motion", "finite_difference_qvel", "resample", "to_motion",
]
