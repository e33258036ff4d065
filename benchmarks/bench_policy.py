"""Training and inference speed of the policy backbones beside LeRobot's stock DP and ACT.

On one recording (ConveyorSort by default, T_obs 9 at 20 Hz, the dynamic tasks' setting), in one
run, on one torch thread: training steps per second at batch 64 (a batch drawn from the
tensorised view, normalised, forward, backward, optimizer step) and milliseconds per chunk of
inference (batch of one, normalisation included), for

* our four backbones at their defaults (``ec2c_gym.policies.backbones``);
* LeRobot's stock Diffusion Policy (its default U-Net (512, 1024, 2048), DDPM with 100 steps)
  and stock ACT (dim 512, 4 encoder / 1 decoder layers, VAE), on the same features.

It also times the view: a batch of 64 windows through the tensorised path against 64 items
through LeRobot's delta-timestamp queries. The policy period at 20 Hz is 50 ms; a chunk of
T_exec = 15 model steps leaves 750 ms for an asynchronous inference.

With ``--obs images`` (a recording made with ``--cameras``) it times the camera policies
instead: ``mlp``, ``act`` (``vision_act``), ``flow`` and ``diffusion`` reading the cameras (no
task state) through the CPU trunk, and ``mlp`` through the ResNet-18 option, from the frames
decoded once (the frame cache's build time is printed).

    python benchmarks/bench_policy.py --dataset data/conveyor [--only mlp,flow]
    python benchmarks/bench_policy.py --dataset data/plug_wrist --obs-history 1 --obs images
"""

from __future__ import annotations

import argparse
import time

import torch

from ec2c_gym.datasets.training_view import OBS_INPUTS


def _batch(view, n: int, gen):
    return view.batch(torch.randint(0, len(view), (n,), generator=gen))


def _stock(name: str, view, t_obs: int):
    from lerobot.configs.types import NormalizationMode
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    mean_std = NormalizationMode.MEAN_STD
    norm = {"STATE": mean_std, "ENV": mean_std, "ACTION": mean_std, "VISUAL": mean_std}
    common = {
        "input_features": view.input_features,
        "output_features": view.output_features,
        "device": "cpu",
        "normalization_mapping": norm,
    }
    if name == "stock DP":
        return DiffusionConfig(n_obs_steps=t_obs, horizon=32, n_action_steps=15, **common)
    return ACTConfig(chunk_size=30, n_action_steps=15, pretrained_backbone_weights=None, **common)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--obs-history", type=int, default=9)
    parser.add_argument("--steps", type=int, default=20, help="timed training steps")
    parser.add_argument("--chunks", type=int, default=10, help="timed inferences")
    parser.add_argument(
        "--only", help="comma-separated backbones to time (default: all, stock ones included)"
    )
    parser.add_argument("--obs", default="state", choices=OBS_INPUTS)
    args = parser.parse_args()
    torch.set_num_threads(1)

    from lerobot.policies.factory import make_pre_post_processors

    from ec2c_gym.datasets.training_view import TrainingView
    from ec2c_gym.policies.backbones import build_config, policy_class

    t_obs, gen = args.obs_history, torch.Generator().manual_seed(0)
    images = args.obs == "images"
    inputs = {"environment_state": not images}
    if images:
        inputs["cameras"] = None  # all of the recording's
        t = time.perf_counter()
        view = TrainingView(args.dataset, "EC2C", t_obs, 30, step=3, cache_frames=True)
        cache = view.frame_cache
        print(
            f"frame cache: {cache.nbytes / 1e6:.0f} MB of frames decoded in "
            f"{time.perf_counter() - t:.1f} s"
        )
        inputs["cache_frames"] = True
    else:
        inputs["cameras"] = ()
        view = TrainingView(args.dataset, "EC2C", t_obs, 30, step=3, environment_state=True)
    _batch(view, 64, gen)  # loads the columns
    t = time.perf_counter()
    for _ in range(20):
        _batch(view, 64, gen)
    tensor_ms = (time.perf_counter() - t) / 20 * 1e3
    t = time.perf_counter()
    for i in range(64):
        view[i * 13 % len(view)]
    lerobot_ms = (time.perf_counter() - t) * 1e3
    print(
        f"view: a batch of 64 in {tensor_ms:.1f} ms (tensorised) vs {lerobot_ms:.0f} ms "
        f"(64 LeRobot items, {lerobot_ms / 64:.2f} ms each): {lerobot_ms / tensor_ms:.0f}x"
    )

    rows = []
    cells = [
        ("mlp", True),
        ("act", False),
        ("diffusion", True),
        ("flow", True),
        ("stock DP", False),
        ("stock ACT", False),
    ]
    if images:
        cells = [
            ("mlp", True),
            ("act", False),
            ("flow", True),
            ("diffusion", True),
            ("mlp resnet18", True),
        ]
    if args.only:
        chosen = set(args.only.split(","))
        cells = [c for c in cells if c[0] in chosen]
    for name, inpaint in cells:
        stock = name.startswith("stock")
        backbone, _, vision = name.partition(" ")
        horizon = 32 if name in ("diffusion", "stock DP") else 30
        flatten = name in ("act", "stock ACT") or backbone in ("mlp", "flow")
        v = TrainingView(
            args.dataset,
            "EC2C",
            t_obs,
            horizon,
            step=3,
            flatten_history=flatten,
            window_environment_state=name == "stock DP",
            **inputs,
        )
        k_max = 10 if inpaint else 0
        config = (
            _stock(name, v, t_obs)
            if stock
            else build_config(backbone, v, t_obs, k_max, vision or "conv")
        )
        policy = policy_class(config)(config)
        stats = dict(v.stats)
        if k_max:
            stats["observation.command_prefix"] = stats["action"]
        pre, _ = make_pre_post_processors(config, dataset_stats=stats)
        opt = config.get_optimizer_preset().build(policy.get_optim_params())
        n_params = sum(p.numel() for p in policy.parameters())

        def batch(n, v=v, k_max=k_max, pre=pre):
            raw = (
                _batch(v, n, gen)
                if not k_max
                else v.batch(torch.randint(0, len(v), (n,), generator=gen), previous_target=True)
            )
            if k_max:
                from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY, training_prefix

                raw[PREFIX_KEY], raw[MASK_KEY] = training_prefix(
                    raw["action"], raw.pop("action_previous"), k_max, gen
                )
            return pre(raw)

        def train_step(policy=policy, opt=opt, batch=batch):
            policy.train()
            loss, _ = policy.forward(batch(64))
            opt.zero_grad()
            loss.backward()
            opt.step()

        train_step()
        t = time.perf_counter()
        for _ in range(args.steps):
            train_step()
        steps_s = args.steps / (time.perf_counter() - t)

        one = batch(1)
        policy.eval()

        def infer(policy=policy, one=one, name=name):
            with torch.inference_mode():
                if name == "stock DP":  # its queue-based predict_action_chunk needs select_action
                    return policy.diffusion.generate_actions(one)
                return policy.predict_action_chunk(one)

        infer()
        t = time.perf_counter()
        for _ in range(args.chunks):
            infer()
        ms = (time.perf_counter() - t) / args.chunks * 1e3
        rows.append(
            f"| {name}{' +inpaint' if inpaint else ''} | {n_params / 1e6:.2f} | "
            f"{steps_s:.1f} | {ms:.1f} |"
        )
        print(rows[-1], flush=True)
    print("| backbone | parameters (M) | training steps/s (batch 64) | inference ms/chunk |")
    print("|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
