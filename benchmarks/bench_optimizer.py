"""Training speed with LeRobot's AdamW preset as torch runs it by default, and fused.

For each backbone (the MLP and the flow policy by default), on one recording (T_obs 1, the
task state, EC2C, batch 64, one torch thread): the milliseconds of one optimizer step and the
training steps per second (batch, forward, backward, optimizer step) with LeRobot's
``AdamWConfig`` (torch's default, one tensor at a time on the CPU) and with
:class:`ec2c_gym.policies.optimizer.FusedAdamWConfig` (the same settings, torch's fused
kernel), timed alternately in one run (the faster of two turns each), and their ratio.

    python benchmarks/bench_optimizer.py --dataset data/plugclear [--only mlp,flow] [--steps 100]
"""

from __future__ import annotations

import argparse
import copy
import time

import torch


def _rate(fn, n: int) -> float:
    """Seconds per call of ``fn``, over ``n`` calls after one warm-up."""
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", required=True, help="a recording")
    parser.add_argument("--only", default="mlp,flow", help="comma-separated backbones")
    parser.add_argument("--steps", type=int, default=100, help="timed training steps each")
    args = parser.parse_args()
    torch.set_num_threads(1)
    from lerobot.optim.optimizers import AdamWConfig
    from lerobot.policies.factory import make_pre_post_processors

    from ec2c_gym.datasets.training_view import TrainingView
    from ec2c_gym.policies.backbones import build_config, policy_class
    from ec2c_gym.policies.optimizer import FusedAdamWConfig

    gen = torch.Generator().manual_seed(0)
    view = TrainingView(args.dataset, "EC2C", 1, 30, step=3, environment_state=True,
                        flatten_history=True)  # fmt: skip
    for backbone in args.only.split(","):
        config = build_config(backbone, view, 1, 0, "conv")
        base = policy_class(config)(config)
        pre, _ = make_pre_post_processors(config, dataset_stats=dict(view.stats))
        preset = config.get_optimizer_preset()
        settings = {"lr": preset.lr, "weight_decay": preset.weight_decay}
        timed: dict[str, list[tuple[float, float]]] = {"default": [], "fused": []}
        for name, cls in (("default", AdamWConfig), ("fused", FusedAdamWConfig)) * 2:
            policy = copy.deepcopy(base).train()
            opt = cls(**settings).build(policy.get_optim_params())

            def step(policy=policy, opt=opt, pre=pre):
                items = torch.randint(0, len(view), (64,), generator=gen)
                loss, _ = policy.forward(pre(view.batch(items)))
                opt.zero_grad()
                loss.backward()
                opt.step()

            steps = _rate(step, args.steps)  # leaves the gradients the optimizer steps on
            timed[name].append((_rate(opt.step, 50), steps))
        (opt_d, step_d), (opt_f, step_f) = (min(timed[k]) for k in ("default", "fused"))
        n = sum(p.numel() for p in base.parameters()) / 1e6
        print(
            f"{backbone} ({n:.2f} M parameters): optimizer step {opt_d * 1e3:.1f} ms default, "
            f"{opt_f * 1e3:.1f} ms fused ({opt_d / opt_f:.1f}x); training "
            f"{1 / step_d:.1f} steps/s default, {1 / step_f:.1f} fused ({step_d / step_f:.2f}x)",
            flush=True,
        )


if __name__ == "__main__":
    main()
