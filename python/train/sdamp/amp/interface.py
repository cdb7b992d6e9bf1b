"""What the AMP algorithm needs from an environment, in one small object.

The algorithm never reaches into the env. The runner builds an ``AmpInterface`` from the env and
the motion library (``sdamp.amp.glue.make_amp_interface``); tests build one from a toy env.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from sdamp.amp.expert import ExpertSampler


@dataclass
class AmpInterface:
    """Accessors of the AMP inputs.

    Attributes:
        obs_group: observation group with the noise-free discriminator features of the current
            state, (num_envs, feature_dim), raw (unnormalized).
        feature_dim: length of one state's feature vector.
        gravity_z_index: index of g_z (projected gravity, pelvis frame, z) in the feature vector;
            the gate reads it from s_t.
        forward_command: returns the commanded forward velocity v_cmd_x in m/s, (num_envs,), of the
            command in force for the step about to be taken.
        terminal_features: (extras, dones) -> (num_envs, feature_dim) true pre-reset features for the
            robots with dones > 0 (other rows are ignored); the pair (s_t, s_terminal) replaces the
            pair (s_t, first state of the next episode).
        expert: sampler of expert transitions from the three clips.
        step_dt: policy step in s.
        task_reward_dt_scaled: True when the env multiplies its task reward terms by step_dt; the
            style reward is then multiplied by step_dt too (same footing).
    """

    obs_group: str
    feature_dim: int
    gravity_z_index: int
    forward_command: Callable[[], torch.Tensor]
    terminal_features: Callable[[dict, torch.Tensor], torch.Tensor]
    expert: ExpertSampler
    step_dt: float
    task_reward_dt_scaled: bool
