"""Facts of Unitree's LAFAN1 retargeting dataset (G1, 29 DoF): the one place they are typed.

Source: Hugging Face dataset ``lvhaidong/LAFAN1_Retargeting_Dataset``, folder ``g1/``
(LAFAN1 motion capture by Ubisoft La Forge, retargeted to the G1 by Unitree).
File format (no header, one row per frame at ``SOURCE_FPS``, ``NUM_COLUMNS`` comma-separated
columns): root (pelvis) position x, y, z (m, world); root orientation quaternion x, y, z, w
(scalar LAST); the 29 joint angles (rad) in ``sdamp.robot.g1.JOINT_NAMES`` order.
"""

from __future__ import annotations

from sdamp.robot import g1

DATASET_URL = "https://huggingface.co/datasets/lvhaidong/LAFAN1_Retargeting_Dataset/resolve/main/g1/"
"""Base URL of the clips: file ``NAME.csv`` downloads from ``DATASET_URL + "NAME.csv"``."""

SOURCE_FPS = 30.0

WALK_CLIP = "walk1_subject1"
RUN_CLIP = "run1_subject2"
RECOVERY_CLIP = "fallAndGetUp2_subject2"
CLIP_NAMES: tuple[str, ...] = (WALK_CLIP, RUN_CLIP, RECOVERY_CLIP)

CLIP_SHA256: dict[str, str] = {
    WALK_CLIP: "79e1c935af738bf2d2392bcb9fbe6381a6394f4f930ec5d933296aaca3f2dcd3",
    RUN_CLIP: "05e17399f5055b813a7c5f158cfd3f2789d38624b7169048287ce54981ae7e31",
    RECOVERY_CLIP: "28071201708ffe46400c6af71c3890323dc52eb791a7e468dfe610a616376c63",
}
"""SHA-256 of each ``NAME.csv`` as published (lowercase hex)."""

DATASET_JOINT_NAMES: tuple[str, ...] = g1.JOINT_NAMES
"""Joint order of the CSV columns 7..35 (the dataset order is Unitree's motor order)."""

ROOT_POS_COLUMNS = ("root_x", "root_y", "root_z")
ROOT_QUAT_COLUMNS = ("quat_x", "quat_y", "quat_z", "quat_w")
COLUMN_NAMES: tuple[str, ...] = ROOT_POS_COLUMNS + ROOT_QUAT_COLUMNS + DATASET_JOINT_NAMES
NUM_COLUMNS = len(COLUMN_NAMES)
assert NUM_COLUMNS == 36


def clip_filename(name: str) -> str:
    """File name of clip ``name`` in the dataset and in ``motions/data/``."""
    return f"{name}.csv"
