"""State-dependent AMP on rsl-rl-lib 5.5.1's PPO, built the way its RND extension is.

The subclass adds its own modules and optimizers (D_rec, D_loco, each with an Adam of its own;
PPO's optimizer holds only actor and critic), adds the style reward of the whole rollout to the
stored rewards in ``compute_returns`` (one discriminator call per rollout; the sum is the one PPO's
time-out bootstrap would have seen), and trains the discriminators in ``update`` after the
rollout whose rewards they produced (so an iteration's rewards come from the pre-update
discriminators).

Per transition (s_t, s_t+1), s = the env's noise-free ``amp`` features, s_t+1 = the true terminal
features for robots that just ended:
    z = rec if |g_z(s_t) + 1| > threshold else loco
    v_hat = clip(v_cmd_x / v_max, 0, 1)
    r_style = -log(max(1 - D_z(s_t, s_t+1 [| v_hat]), 1e-4))
    r_total = task_reward_scale * r_task + lambda_amp * r_style * (step_dt if the task terms are dt-scaled else 1)
"""

from __future__ import annotations

from importlib import metadata

import torch
import torch.distributed as dist
from tensordict import TensorDict

from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv
from rsl_rl.extensions import resolve_symmetry_config
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_class, resolve_obs_groups

from sdamp.amp.critic_optim import ActorCriticOptimizer
from sdamp.amp.discriminator import Discriminator
from sdamp.robot.gate import route_rec, v_hat as compute_v_hat
from sdamp.amp.interface import AmpInterface
from sdamp.amp.mirror_loss import MirrorLoss
from sdamp.amp.replay import TransitionReplay
from sdamp.config.train_cfg import check_amp_cfg

DISC_KEYS = ("rec", "loco")
"""The two discriminator slots. With ``amp.discriminators`` ``gated`` (the paper) D_rec and D_loco
sit behind the gate; with ``global`` (the ablation baseline) every transition goes to one
unconditioned discriminator, the ``rec`` slot, whose expert batch mixes all three clips in equal
shares (``ExpertSampler.all_clips``), and D_loco stays untrained."""
RSL_RL_VERSION = "5.5.1"
"""The rsl-rl-lib release this subclass is written against (process_env_step/update/save/load)."""

if metadata.version("rsl-rl-lib") != RSL_RL_VERSION:
    raise ImportError(f"sdamp.amp needs rsl-rl-lib=={RSL_RL_VERSION} (requirements.txt), found {metadata.version('rsl-rl-lib')}")


def loads_discriminators(load_cfg: dict | None) -> bool:
    """Whether a checkpoint load with this ``load_cfg`` restores the discriminators' weights and
    optimizers (``sdamp.amp.runner.WITHOUT_DISCRIMINATORS`` says no)."""
    return load_cfg is None or bool(load_cfg.get("discriminators", True))


class AmpPPO(PPO):
    """PPO + two gated AMP discriminators.

    ``amp_cfg`` keys: lambda_amp, gate_threshold, v_max, replay_capacity, disc_batch_size,
    disc_updates_per_iter, disc_update_interval (train the discriminators every k-th iteration;
    the replay still takes every rollout), disc_max_grad_norm, loco_condition (D_loco takes v_hat;
    False: the no-v_hat ablation), disc (Discriminator kwargs: hidden_dims,
    activation, learning_rate, gp_weight, logit_reg_weight, weight_decay), seed.
    """

    def __init__(
        self,
        actor,
        critic,
        storage: RolloutStorage,
        amp_cfg: dict,
        amp_interface: AmpInterface,
        num_steps_per_env: int,
        critic_learning_rate: float | None = None,
        **ppo_kwargs,
    ) -> None:
        super().__init__(actor, critic, storage, **ppo_kwargs)
        if self.symmetry is not None:
            # The same mirror loss without the actor pass it does not need (sdamp.amp.mirror_loss).
            self.symmetry = MirrorLoss(**ppo_kwargs["symmetry_cfg"])
        if critic_learning_rate is not None:
            # The critic on its own fixed rate (sdamp.amp.critic_optim explains why).
            self.optimizer = ActorCriticOptimizer(self.actor.parameters(), self.critic.parameters(),
                                                  self.learning_rate, float(critic_learning_rate))
        self.amp = amp_interface
        self.amp_cfg = dict(amp_cfg)
        self.lambda_amp = float(amp_cfg["lambda_amp"])
        self.gate_threshold = float(amp_cfg["gate_threshold"])
        self.v_max = float(amp_cfg["v_max"])
        self.disc_batch_size = int(amp_cfg["disc_batch_size"])
        self.disc_updates_per_iter = int(amp_cfg["disc_updates_per_iter"])
        self.disc_max_grad_norm = amp_cfg.get("disc_max_grad_norm")
        check_amp_cfg(amp_cfg)
        self.disc_update_interval = int(amp_cfg.get("disc_update_interval", 1))
        cap = amp_cfg.get("disc_max_policy_accuracy")
        self.disc_max_policy_accuracy = None if cap is None else float(cap)
        self.discriminators = str(amp_cfg.get("discriminators", "gated"))
        self.loco_condition = bool(amp_cfg.get("loco_condition", True))
        self.num_amp_updates = 0
        # Style reward on the task reward's dt footing.
        self.style_scale = self.lambda_amp * (self.amp.step_dt if self.amp.task_reward_dt_scaled else 1.0)
        self.task_scale = float(amp_cfg.get("task_reward_scale", 1.0))
        self.max_untrained_updates = int(amp_cfg.get("max_untrained_updates", 200))
        self.reset_discriminators()
        # Rollout buffers of this iteration's AMP transitions, allocated here, not under inference_mode.
        n, f = storage.num_envs, self.amp.feature_dim
        self.num_steps_per_env = int(num_steps_per_env)
        self.amp_s = torch.zeros(self.num_steps_per_env, n, f, device=self.device)
        self.amp_s_next = torch.zeros(self.num_steps_per_env, n, f, device=self.device)
        self.amp_v_hat = torch.zeros(self.num_steps_per_env, n, device=self.device)
        self.amp_rec = torch.zeros(self.num_steps_per_env, n, dtype=torch.bool, device=self.device)
        self.amp_style = torch.zeros(self.num_steps_per_env, n, device=self.device)
        self.amp_step = 0
        self._s_t: torch.Tensor | None = None
        self._v_cmd_x: torch.Tensor | None = None
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(amp_cfg.get("seed", 0)) * 1000 + self.gpu_global_rank)

    def reset_discriminators(self) -> None:
        """Fresh D_rec and D_loco (weights, normalizers, optimizers) and empty replay buffers, from
        the config (run.py ``--reset-discriminators`` calls it after loading a checkpoint)."""
        f = self.amp.feature_dim
        disc_kwargs = dict(self.amp_cfg["disc"])
        self.disc = torch.nn.ModuleDict({
            "rec": Discriminator(f, 0, device=self.device, **disc_kwargs),
            "loco": Discriminator(f, 1 if self.loco_condition else 0, device=self.device, **disc_kwargs),
        })
        cap = int(self.amp_cfg["replay_capacity"])
        self.replay = {
            "rec": TransitionReplay(cap, f, 0, self.device),
            "loco": TransitionReplay(cap, f, 1, self.device),
        }
        self.untrained_rounds = {k: 0 for k in DISC_KEYS}
        # Update rounds in a row in which the accuracy cap skipped every discriminator step (the
        # discriminator did not change); logged as loss/<key>/capped_rounds, not checkpointed.
        self.capped_rounds = {k: 0 for k in DISC_KEYS}

    def act(self, obs: TensorDict) -> torch.Tensor:
        """PPO's act, plus a record of s_t (noise-free features) and the forward command."""
        self._s_t = obs[self.amp.obs_group].clone()
        self._v_cmd_x = self.amp.forward_command().to(self.device).reshape(-1).clone()
        return super().act(obs)

    def process_env_step(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        """Record the AMP transition and its route, then hand the scaled task reward to PPO (which
        bootstraps time-outs); the style reward joins it in ``compute_returns``."""
        s_t = self._s_t
        s_next = obs[self.amp.obs_group].clone()
        done = dones.reshape(-1) > 0
        if bool(done.any()):
            # Never pair an episode's last state with the next episode's first.
            terminal = self.amp.terminal_features(extras, dones).to(self.device)
            s_next[done] = terminal[done]
        rec = route_rec(s_t[:, self.amp.gravity_z_index], self.gate_threshold)
        if self.discriminators == "global":
            rec = torch.ones_like(rec)
        vh = compute_v_hat(self._v_cmd_x, self.v_max)
        k = self.amp_step
        self.amp_s[k].copy_(s_t)
        self.amp_s_next[k].copy_(s_next)
        self.amp_v_hat[k].copy_(vh)
        self.amp_rec[k].copy_(rec)
        self.amp_step += 1
        # The style reward is added to the stored rewards in compute_returns, for the whole rollout
        # at once (the same pre-update discriminators; addition commutes with the bootstrap).
        super().process_env_step(obs, self.task_scale * rewards, dones, extras)

    @torch.no_grad()
    def compute_style_reward(self, s: torch.Tensor, s_next: torch.Tensor, v_hat: torch.Tensor, rec: torch.Tensor) -> torch.Tensor:
        """r_style of each transition by the discriminator its s_t routes to, each discriminator
        run on its own rows only. Shapes: s, s_next (B, F), v_hat (B,), rec (B,) bool -> (B,)."""
        style = torch.zeros(s.shape[0], device=s.device)
        if bool(rec.any()):
            style[rec] = self.disc["rec"].style_reward(s[rec], s_next[rec])
        loco = ~rec
        if bool(loco.any()):
            cond = v_hat[loco].unsqueeze(-1) if self.loco_condition else None
            style[loco] = self.disc["loco"].style_reward(s[loco], s_next[loco], cond)
        return style

    def compute_returns(self, obs: TensorDict) -> None:
        """Add lambda_amp * r_style of the whole rollout to the stored rewards (one discriminator
        call per discriminator, not one per step), then PPO's returns and advantages."""
        k = self.amp_step
        n = self.amp_s.shape[1]
        style = self.compute_style_reward(self.amp_s[:k].flatten(0, 1), self.amp_s_next[:k].flatten(0, 1),
                                          self.amp_v_hat[:k].flatten(0, 1), self.amp_rec[:k].flatten(0, 1)).view(k, n)
        self.amp_style[:k].copy_(style)
        self.storage.rewards[:k] += self.style_scale * style.unsqueeze(-1)
        super().compute_returns(obs)

    def rollout_stats(self) -> dict[str, float]:
        """Means over the stored rollout: style reward (unscaled and as added), rec occupancy."""
        k = max(self.amp_step, 1)
        style = self.amp_style[:k]
        rec = self.amp_rec[:k].float()
        return {
            "style_reward": style.mean().item(),
            "style_reward_scaled": self.style_scale * style.mean().item(),
            "gate_rec_fraction": rec.mean().item(),
            "v_hat_mean": self.amp_v_hat[:k].mean().item(),
        }

    def update(self) -> dict[str, float]:
        """PPO update, then the discriminator updates on this rollout's transitions (+ replay)."""
        loss_dict = super().update()
        loss_dict.update(self.update_discriminators())
        return loss_dict

    def update_discriminators(self) -> dict[str, float]:
        """Move the rollout into the replay buffers, then train D_rec and D_loco.

        In a distributed run every rank takes part in every collective, whether or not it has
        samples for a discriminator: the decision to train one is made on the all-reduced count.
        """
        k = self.amp_step
        s = self.amp_s[:k].flatten(0, 1)
        s_next = self.amp_s_next[:k].flatten(0, 1)
        vh = self.amp_v_hat[:k].flatten(0, 1)
        rec = self.amp_rec[:k].flatten(0, 1)
        new = {
            "rec": (s[rec], s_next[rec], torch.zeros(int(rec.sum()), 0, device=self.device)),
            "loco": (s[~rec], s_next[~rec], vh[~rec].unsqueeze(-1)),
        }
        for key in DISC_KEYS:
            self.replay[key].insert(*new[key])
        self.amp_step = 0
        self.num_amp_updates += 1
        info: dict[str, float] = {}
        if (self.num_amp_updates - 1) % self.disc_update_interval != 0:
            return {f"{key}/trained": 0.0 for key in DISC_KEYS}
        for key in DISC_KEYS:
            info.update({f"{key}/{name}": v for name, v in self._train_one(key, new[key][0]).items()})
        return info

    def _sample_batches(self, key: str):
        pol_s, pol_n, pol_c = self.replay[key].sample(self.disc_batch_size, self.generator)
        if key == "rec":
            draw = self.amp.expert.all_clips if self.discriminators == "global" else self.amp.expert.rec
            expert = draw(self.disc_batch_size, self.generator)
            return expert, (pol_s, pol_n, None)
        if not self.loco_condition:
            return self.amp.expert.loco_unconditioned(self.disc_batch_size, self.generator), (pol_s, pol_n, None)
        expert = self.amp.expert.loco(pol_c.squeeze(-1), self.generator)
        return expert, (pol_s, pol_n, pol_c)

    def _global_sum(self, value: float) -> float:
        if not self.is_multi_gpu:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return float(t.item())

    def _train_one(self, key: str, new_states: torch.Tensor) -> dict[str, float]:
        disc = self.disc[key]
        has_data = len(self.replay[key]) > 0
        # Normalizer: raw features of this rollout's routed policy states and of expert states.
        if has_data:
            expert, _ = self._sample_batches(key)
            disc.update_normalization(torch.cat([new_states, expert[0]]))
        else:
            disc.update_normalization(torch.zeros(0, disc.feature_dim, device=self.device))
        ranks_with_data = self._global_sum(1.0 if has_data else 0.0)
        sums: dict[str, float] = {}
        if ranks_with_data == 0:
            self._count_untrained(key)
            return {"trained": 0.0}
        self.untrained_rounds[key] = 0
        params = list(disc.trunk.parameters())
        skipped = 0
        for _ in range(self.disc_updates_per_iter):
            disc.optimizer.zero_grad()
            if has_data:
                expert, policy = self._sample_batches(key)
                loss, step_info = disc.compute_loss(expert, policy, self.generator)
                for name, v in step_info.items():
                    sums[name] = sums.get(name, 0.0) + v
                if not torch.isfinite(loss):
                    raise RuntimeError(f"D_{key}: discriminator loss is {loss.item()} at AMP update {self.num_amp_updates} "
                                       f"({', '.join(f'{n} {v:.4g}' for n, v in step_info.items())}); it can no longer be "
                                       "trained. Resume from an earlier checkpoint with a smaller amp.disc.learning_rate "
                                       "or a larger amp.disc.gp_weight")
            if self.disc_max_policy_accuracy is not None:
                # Every rank decides alike, on the mean policy accuracy of the ranks with data.
                acc = self._global_sum(step_info["acc_policy"] if has_data else 0.0) / ranks_with_data
                if acc > self.disc_max_policy_accuracy:
                    skipped += 1
                    continue
            if has_data:
                loss.backward()
            if self.is_multi_gpu:
                # Mean gradient over the ranks that had data; ranks without data send zeros.
                flat = torch.cat([
                    (p.grad if p.grad is not None else torch.zeros_like(p)).reshape(-1) for p in params
                ])
                dist.all_reduce(flat)
                flat /= ranks_with_data
                offset = 0
                for p in params:
                    num = p.numel()
                    p.grad = flat[offset:offset + num].view_as(p).clone()
                    offset += num
            elif not has_data:
                continue
            if self.disc_max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(params, float(self.disc_max_grad_norm))
            disc.optimizer.step()
        out = {name: v / self.disc_updates_per_iter for name, v in sums.items()}
        out["trained"] = 1.0
        out["skipped_steps"] = skipped / self.disc_updates_per_iter
        if self.disc_max_policy_accuracy is not None:
            self.capped_rounds[key] = self.capped_rounds[key] + 1 if skipped == self.disc_updates_per_iter else 0
            out["capped_rounds"] = float(self.capped_rounds[key])
        out["replay_size"] = float(len(self.replay[key]))
        return out

    def _count_untrained(self, key: str) -> None:
        """One more update round in which D_key had no policy transition; past
        ``max_untrained_updates`` in a row a gated discriminator stops the run, naming itself."""
        if self.discriminators == "global" and key == "loco":
            return  # untrained by design in the global ablation
        self.untrained_rounds[key] += 1
        if self.untrained_rounds[key] > self.max_untrained_updates:
            raise RuntimeError(
                f"D_{key}: no policy transition reached it for {self.untrained_rounds[key]} update rounds in a row "
                f"(replay empty; the gate at |g_z + 1| > {self.gate_threshold} routed every robot to the other "
                f"discriminator), so it is no longer trained. Give the env starts that reach it (e.g. fallen starts "
                f"for D_rec) or raise amp.max_untrained_updates ({self.max_untrained_updates})")

    def train_mode(self) -> None:
        super().train_mode()
        self.disc.train()

    def eval_mode(self) -> None:
        super().eval_mode()
        self.disc.eval()

    def save(self) -> dict:
        saved = super().save()
        saved["amp_state_dict"] = {
            "disc": {k: self.disc[k].state_dict() for k in DISC_KEYS},
            "disc_optimizer": {k: self.disc[k].optimizer.state_dict() for k in DISC_KEYS},
            "replay": {k: self.replay[k].state_dict() for k in DISC_KEYS},
            "generator": self.generator.get_state(),
            "num_amp_updates": self.num_amp_updates,
        }
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        it = super().load(loaded_dict, load_cfg, strict)
        if load_cfg is None or load_cfg.get("amp", True):
            amp = loaded_dict["amp_state_dict"]
            if loads_discriminators(load_cfg):
                for k in DISC_KEYS:
                    self.disc[k].load_state_dict(amp["disc"][k], strict=strict)
                    self.disc[k].optimizer.load_state_dict(amp["disc_optimizer"][k])
            self.num_amp_updates = int(amp.get("num_amp_updates", 0))
            self.load_rank_state(amp)
        return it

    def load_slim(self, loaded: dict, strict: bool = True, load_cfg: dict | None = None) -> None:
        """Weights and normalizers of a slim checkpoint (``sdamp.amp.runner.slim_state``); the
        optimizers keep their fresh state, PPO's at the saved learning rate; replay stays empty.
        A ``load_cfg`` with ``discriminators`` False keeps the fresh discriminators (their counters
        and generator are still loaded), as ``load`` does."""
        self._raw_actor.load_state_dict(loaded["actor_state_dict"], strict=strict)
        self._raw_critic.load_state_dict(loaded["critic_state_dict"], strict=strict)
        self.learning_rate = float(loaded["learning_rate"])
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate
        amp = loaded["amp_state_dict"]
        if loads_discriminators(load_cfg):
            for k in DISC_KEYS:
                self.disc[k].load_state_dict(amp["disc"][k], strict=strict)
        self.num_amp_updates = int(amp.get("num_amp_updates", 0))
        self.generator.set_state(amp["generator"])

    def load_rank_state(self, amp: dict) -> None:
        """Restore the per-rank parts (replay buffers, sampling generator)."""
        for k in DISC_KEYS:
            self.replay[k].load_state_dict(amp["replay"][k])
        self.generator.set_state(amp["generator"])

    def broadcast_parameters(self) -> None:
        super().broadcast_parameters()
        for k in DISC_KEYS:
            for tensor in self.disc[k].state_dict().values():
                dist.broadcast(tensor, src=0)

    @staticmethod
    def construct_algorithm(obs: TensorDict, env: VecEnv, cfg: dict, device: str, amp_interface: AmpInterface | None = None) -> "AmpPPO":
        """Build actor, critic, storage and the AMP algorithm from an rsl-rl style train cfg dict."""
        if amp_interface is None:
            raise ValueError("AmpPPO.construct_algorithm needs an amp_interface")
        alg_class, alg_cfg = resolve_class(cfg["algorithm"])
        actor_class, actor_cfg = resolve_class(cfg["actor"])
        critic_class, critic_cfg = resolve_class(cfg["critic"])
        cfg["obs_groups"] = resolve_obs_groups(obs, cfg["obs_groups"], ["actor", "critic"])
        sym = alg_cfg.get("symmetry_cfg")
        if sym is not None and sym.get("use_data_augmentation"):
            raise ValueError("symmetry_cfg.use_data_augmentation: not supported (sdamp.envs.mirror mirrors only the "
                             "policy group; the critic would see unmirrored copies); use the mirror loss alone")
        alg_cfg = resolve_symmetry_config(alg_cfg, env)  # hands the env to the mirror function
        if amp_interface.obs_group not in obs:
            raise ValueError(f"observation group '{amp_interface.obs_group}' (AMP features) not in env observations {list(obs.keys())}")
        actor = actor_class(obs, cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(device)
        critic = critic_class(obs, cfg["obs_groups"], "critic", 1, **critic_cfg).to(device)
        storage = RolloutStorage("rl", env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device)
        alg = alg_class(
            actor, critic, storage, amp_interface=amp_interface, num_steps_per_env=cfg["num_steps_per_env"],
            device=device, multi_gpu_cfg=cfg.get("multi_gpu"), **alg_cfg,
        )
        alg.compile(cfg.get("torch_compile_mode"))  # rsl-rl-lib's: None leaves actor and critic eager
        return alg
