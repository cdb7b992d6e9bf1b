"""Which AMP features give the policy away: a checkpoint's training-env transitions against the
expert transitions its discriminators are shown, feature by feature (``sdamp.amp.diagnose``).

    python tools/amp_diagnose.py RUN_OR_POLICY_DIR [--checkpoint FILE] [--robots 64] [--rollouts 4]
                                 [--top 20] [--json OUT.json] [--seed 0]

RUN_OR_POLICY_DIR is a run directory (its newest checkpoint) or a shipped policy folder (its
checkpoint.pt). Its train config builds the training env with ``--robots`` robots (resets,
curricula, randomization and commands as in training; the checkpoint's curriculum levels), and
the actor runs ``--rollouts`` rollouts with sampled actions, no update. For D_loco and D_rec it
prints: the trained discriminator's accuracy on these samples, a logistic regression's held-out
accuracy per feature group, and the ``--top`` columns whose one-threshold accuracy is highest
(0.5: no signal; 1.0: that column alone separates policy from expert), with the standardized mean
difference and the accuracy of the column's rate of change over the pair. ``--json`` writes every
column. Exit status 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


SCREEN_VARIANTS: tuple[tuple[str, dict], ...] = (
    ("the run's discriminator settings", {}),
    ("+ lsgan", {"objective": "lsgan"}),
    ("+ lsgan, lr 1e-5, gp 40", {"objective": "lsgan", "learning_rate": 1e-5, "gp_weight": 40.0}),
    ("+ lsgan, instance noise 1.0", {"objective": "lsgan", "instance_noise_std": 1.0}),
    ("+ lsgan, instance noise 2.0", {"objective": "lsgan", "instance_noise_std": 2.0}),
    ("+ lsgan, instance noise 3.0", {"objective": "lsgan", "instance_noise_std": 3.0}),
    ("+ lsgan, weight decay 1e-3", {"objective": "lsgan", "weight_decay": 1e-3}),
)
"""Discriminator settings ``--screen`` compares, each a change of the run's own ``amp.disc``."""


def feature_groups(names) -> dict[str, slice]:
    """Contiguous column groups: the base terms, and joints split into legs, waist and arms."""
    from sdamp.motions.features import FEATURE_LAYOUT

    groups = {}
    for term, sl in FEATURE_LAYOUT.items():
        if term in ("joint_pos", "joint_vel"):
            groups[f"{term}:legs"] = slice(sl.start, sl.start + 12)
            groups[f"{term}:waist"] = slice(sl.start + 12, sl.start + 15)
            groups[f"{term}:arms"] = slice(sl.start + 15, sl.stop)
        else:
            groups[term] = sl
    return groups


def markdown(out: dict, top: int) -> str:
    """The printed summary as markdown: per discriminator, the trained D's accuracy, the group
    accuracies and the ``top`` columns."""
    lines = [f"Checkpoint `{out['checkpoint']}`, {out['robots']} robots x {out['rollouts']} rollouts "
             "(tools/amp_diagnose.py).", ""]
    for key, d in out["discriminators"].items():
        acc, vc = d["trained_disc"], d["velocity_consistency"]
        vz = f", {100 * d['v_hat_zero_share']:.1f} % of them at v_hat 0" if key == "loco" else ""
        lines += [f"**D_{key}** ({d['transitions']} policy transitions{vz}): trained D's accuracy expert "
                  f"{acc['acc_expert']:.3f} / policy {acc['acc_policy']:.3f}; velocity consistency "
                  f"|(q'-q)/dt - (qd+qd')/2| policy {vc['abs_mean_policy']:.3f} vs expert {vc['abs_mean_expert']:.3f} "
                  f"rad/s (best one joint {vc['acc_1d_max']:.3f}).", "",
                  "| group (logistic regression, held out) | accuracy |", "|---|---|"]
        lines += [f"| {k} | {v:.3f} |" for k, v in sorted(d["group_accuracy"].items(), key=lambda kv: -kv[1])]
        lines += ["", "| feature | policy mean ± std | expert mean ± std | smd | acc_1d | acc_1d of rate |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['feature']} | {r['policy_mean']:+.3f} ± {r['policy_std']:.3f} | {r['expert_mean']:+.3f} ± "
                  f"{r['expert_std']:.3f} | {r['smd']:+.2f} | {r['acc_1d']:.3f} | {r['acc_1d_rate']:.3f} |"
                  for r in d["columns"][:top]]
        lines.append("")
    for key, rows in out.get("screen", {}).items():
        lines += [f"**Fresh D_{key}, {out['screen_updates']} updates on these transitions** (held-out):", "",
                  "| discriminator | expert acc | policy acc | style reward policy / expert |", "|---|---|---|---|"]
        lines += [f"| {r['variant']} | {r['acc_expert']:.3f} | {r['acc_policy']:.3f} | {r['reward_policy']:.3f} / "
                  f"{r['reward_expert']:.3f} |" for r in rows]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="amp_diagnose.py", description=__doc__.split("\n\n")[0])
    p.add_argument("source", type=Path, metavar="RUN_OR_POLICY_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint file (default: the newest / checkpoint.pt)")
    p.add_argument("--robots", type=int, default=64, help="robots in the env (default 64)")
    p.add_argument("--rollouts", type=int, default=4, help="rollouts of the run's num_steps_per_env steps (default 4)")
    p.add_argument("--threads", type=int, default=1, help="physics threads (default 1)")
    p.add_argument("--top", type=int, default=20, help="columns printed per discriminator (default 20)")
    p.add_argument("--seed", type=int, default=0, help="env and sampling seed (default 0)")
    p.add_argument("--json", type=Path, default=None, help="write every column's numbers here")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="change the run's train config before building (e.g. amp.expert_gate_consistent=true); "
                        "VALUE is JSON; repeatable")
    p.add_argument("--screen", type=int, default=0, metavar="UPDATES",
                   help="also train fresh discriminators of each SCREEN_VARIANTS setting for UPDATES steps on "
                        "these policy transitions and print their held-out accuracy (0: skip)")
    p.add_argument("--markdown", type=Path, default=None,
                   help="write the printed tables as markdown here (the tables of docs/training.md)")
    args = p.parse_args(argv)
    for name in ("robots", "rollouts", "threads", "top"):
        if getattr(args, name) < 1:
            p.error(f"--{name}: {getattr(args, name)} must be >= 1")
    from sdamp.eval.probe import run_or_policy_checkpoint

    ckpt = run_or_policy_checkpoint(p, args.source, args.checkpoint)

    import numpy as np
    import torch

    from sdamp.amp.diagnose import (collect, disc_accuracy, expert_like, feature_table, group_accuracy, ks_accuracy,
                                    logistic_accuracy,
                                    velocity_consistency)
    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import from_dict, to_rsl_rl_dict
    from sdamp.motions.features import FEATURE_NAMES

    torch.set_num_threads(1)
    cfg = from_dict(json.loads((args.source / "train_cfg.json").read_text()))
    from sdamp.config.train_cfg import set_value

    for item in args.overrides:
        key, sep, text = item.partition("=")
        try:
            set_value(cfg, key, json.loads(text))
        except (ValueError, json.JSONDecodeError) as e:
            p.error(f"--set {item}: {e}")
    cfg.runner.num_envs, cfg.runner.threads, cfg.runner.seed = args.robots, args.threads, args.seed
    seed_everything(args.seed)
    env, amp_interface, _ = build_env(cfg)
    runner = AmpRunner(env, to_rsl_rl_dict(cfg), amp_interface, log_dir=None, printer=lambda s: None)
    runner.load(ckpt)
    t0 = time.time()
    print(f"{ckpt}: {args.rollouts} rollouts x {cfg.runner.num_steps_per_env} steps x {args.robots} robots ...",
          file=sys.stderr, flush=True)
    data = collect(runner, args.rollouts)
    env.close()
    print(f"collected in {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    g = torch.Generator().manual_seed(args.seed)
    out = {"checkpoint": str(ckpt), "robots": args.robots, "rollouts": args.rollouts, "discriminators": {}}
    groups = feature_groups(FEATURE_NAMES)
    for key in ("loco", "rec"):
        pol = data[key]
        if len(pol) < 50:
            print(f"\nD_{key}: only {len(pol)} policy transitions routed here; skipped")
            continue
        exp = expert_like(runner.alg, key, pol, g)
        acc = disc_accuracy(runner.alg.disc[key], pol, exp, with_cond=(key == "loco"))
        grp = group_accuracy(pol, exp, groups, seed=args.seed)
        rows = feature_table(pol, exp, FEATURE_NAMES, float(amp_interface.step_dt))
        res_p = velocity_consistency(pol, float(amp_interface.step_dt))
        res_e = velocity_consistency(exp, float(amp_interface.step_dt))
        consistency = {"abs_mean_policy": float(np.abs(res_p).mean()), "abs_mean_expert": float(np.abs(res_e).mean()),
                       "acc_1d_max": max(ks_accuracy(res_p[:, j], res_e[:, j]) for j in range(res_p.shape[1])),
                       "acc_logistic": logistic_accuracy(res_p, res_e, args.seed)}
        out["discriminators"][key] = {"transitions": len(pol), "v_hat_zero_share": float((pol.v_hat == 0).mean()), "trained_disc": acc, "group_accuracy": grp,
                                   "velocity_consistency": consistency, "columns": rows}
        extra = (f", v_hat mean {pol.v_hat.mean():.3f}, {100 * (pol.v_hat == 0).mean():.1f} % at v_hat 0 (judged against "
                 "the walk clip alone)") if key == "loco" else ""
        print(f"\nD_{key}: {len(pol)} policy transitions{extra}")
        print(f"  trained D on these samples: expert acc {acc['acc_expert']:.3f}, policy acc {acc['acc_policy']:.3f}, "
              f"mean logits {acc['logit_expert']:+.2f} / {acc['logit_policy']:+.2f}")
        print("  logistic regression per group (held-out accuracy): "
              + ", ".join(f"{k} {v:.3f}" for k, v in sorted(grp.items(), key=lambda kv: -kv[1])))
        print(f"  velocity consistency |(q'-q)/dt - (qd+qd')/2|: policy {consistency['abs_mean_policy']:.3f}, "
              f"expert {consistency['abs_mean_expert']:.3f} rad/s; best one-joint accuracy {consistency['acc_1d_max']:.3f}, all joints (logistic) {consistency['acc_logistic']:.3f}")
        print(f"  {'feature':42s} {'policy mean±std':>18s} {'expert mean±std':>18s} {'smd':>7s} {'acc_1d':>6s} {'rate':>6s}")
        for r in rows[: args.top]:
            print(f"  {r['feature']:42s} {r['policy_mean']:+8.3f}±{r['policy_std']:<8.3f} {r['expert_mean']:+8.3f}±"
                  f"{r['expert_std']:<8.3f} {r['smd']:+7.2f} {r['acc_1d']:6.3f} {r['acc_1d_rate']:6.3f}")
    if args.screen > 0:
        from sdamp.amp.diagnose import screen_discriminator

        base = dict(cfg.amp.disc.__dict__)
        out["screen"], out["screen_updates"] = {}, args.screen
        for key in ("loco", "rec"):
            if len(data[key]) < 50:
                continue
            print(f"\nD_{key}: fresh discriminators, {args.screen} updates of {cfg.amp.disc_batch_size} on these "
                  "policy transitions (held-out accuracy; mean style reward of held-out policy / expert rows)")
            rows = []
            for name, change in SCREEN_VARIANTS:
                kwargs = {**base, "hidden_dims": tuple(base["hidden_dims"]), **change}
                r = screen_discriminator(runner.alg, key, data[key], kwargs, args.screen, cfg.amp.disc_batch_size, args.seed)
                rows.append({"variant": name, **r})
                print(f"  {name:36s} expert {r['acc_expert']:.3f} policy {r['acc_policy']:.3f} "
                      f"reward {r['reward_policy']:.3f} / {r['reward_expert']:.3f}", flush=True)
            out["screen"][key] = rows
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown(out, args.top))
        print(f"wrote {args.markdown}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
