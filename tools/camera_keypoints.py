"""What a camera policy sees and attends to: its spatial-softmax keypoints and its saliency.

Rebuilds a camera run's training view on ``--dataset`` (as ``tools/loss_by_phase.py`` does),
takes the frames ``--frames`` (indices within the episode, 60 a second) of one validation
episode and draws, for each, three panels of the camera's centre crop (what the encoder reads in
evaluation):

- the frame, with each spatial-softmax keypoint (the expected image position of one feature
  map's softmax) as a dot, numbered;
- the attention: the keypoints' softmax maps summed, upsampled to the crop;
- the saliency: the gradient of the chunk's commanded TCP translation (the first executed
  row's three position entries, each separately, absolute values summed) with respect to the
  pixels, the largest over the colour channels.

    python tools/camera_keypoints.py RUN --dataset DATA --out keypoints.png
        [--camera wrist] [--episode E] [--frames 150,250,300,350]

Only for the MLP camera policies (``--policy mlp --obs images``). Prints one line a frame: the
keypoints' mean distance from the crop's centre and the share of the saliency inside the
attention's top 10 % of pixels.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional

from ec2c_gym.policies.checkpoint import load_checkpoint
from ec2c_gym.policies.train import spec_view
from ec2c_gym.policies.vision import CameraEncoder, CameraTrunk


def camera_maps(encoder: CameraEncoder, images: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """``(crops (B, h, w, C) in [0, 1], attention (B, K, h', w'))`` of the encoder's eval crop."""
    crops = encoder._cropped(images)
    maps = encoder.keypoints.project(CameraTrunk.forward(encoder, images))
    b, k, h, w = maps.shape
    attention = torch.softmax(maps.flatten(start_dim=2), dim=-1).reshape(b, k, h, w)
    return crops.permute(0, 2, 3, 1).numpy(), attention.numpy()


def keypoints_xy(attention: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The expected pixel position (x, y) of each map's softmax on a crop of ``size`` (h, w)."""
    _, _, h, w = attention.shape
    ys, xs = np.linspace(-1.0, 1.0, h), np.linspace(-1.0, 1.0, w)
    x = (attention * xs[None, None, None, :]).sum((2, 3))
    y = (attention * ys[None, None, :, None]).sum((2, 3))
    ch, cw = size
    return np.stack([(x + 1) / 2 * (cw - 1), (y + 1) / 2 * (ch - 1)], axis=-1)


def saliency(policy: Any, batch: dict[str, torch.Tensor], key: str) -> np.ndarray:
    """|d (first executed row's TCP position) / d pixel|, summed over x, y, z, max over colour,
    on the encoder's crop ``(B, h, w)``."""
    encoder = policy.vision.encoders[key.replace(".", "_")]
    crops = encoder._cropped(batch[key]).detach().requires_grad_(True)
    original = encoder._cropped
    encoder._cropped = lambda images: crops  # the gradient is taken at the crop
    try:
        images = policy.vision(batch)
        chunk = policy._chunk(batch, images)
    finally:
        encoder._cropped = original
    total = torch.zeros_like(crops)
    for axis in range(3):
        (grad,) = torch.autograd.grad(chunk[:, 0, axis].sum(), crops, retain_graph=True)
        total += grad.abs()
    return total.amax(dim=1).numpy()


def draw(rows: list[dict[str, Any]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 3, figsize=(7.2, 2.4 * len(rows)), squeeze=False)
    for ax_row, row in zip(axes, rows, strict=True):
        crop, att, sal, xy = row["crop"], row["attention"], row["saliency"], row["xy"]
        ax_row[0].imshow(crop)
        ax_row[0].scatter(xy[:, 0], xy[:, 1], s=14, c="yellow", edgecolors="black", lw=0.5)
        for i, (x, y) in enumerate(xy):
            ax_row[0].annotate(str(i), (x, y), fontsize=5, color="white")
        ax_row[0].set_ylabel(f"frame {row['frame']}", fontsize=8)
        ax_row[1].imshow(crop)
        ax_row[1].imshow(att, cmap="inferno", alpha=0.6)
        ax_row[2].imshow(crop.mean(-1), cmap="gray")
        ax_row[2].imshow(sal, cmap="viridis", alpha=0.7)
        for ax in ax_row:
            ax.set_xticks([])
            ax.set_yticks([])
    for ax, name in zip(axes[0], ("keypoints", "attention", "saliency"), strict=True):
        ax.set_title(name, fontsize=9)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def keypoint_rows(
    run: Path, dataset: Path, camera: str, episode: int | None, frames: list[int]
) -> tuple[list[dict[str, Any]], int]:
    """One row a frame (crop, attention, saliency, keypoints) and the episode they come from."""
    policy, pre, _, spec = load_checkpoint(run / "pretrained_model")
    if getattr(policy, "vision", None) is None:
        raise ValueError(f"{run} is not an MLP camera policy")
    key = f"observation.images.{camera}"
    if key.replace(".", "_") not in policy.vision.encoders:
        raise ValueError(f"{run} reads no camera {camera!r}")
    settings = json.loads((run / "train_settings.json").read_text())
    view = spec_view(spec, dataset, settings)
    if episode is None:
        episode = json.loads((run / "split.json").read_text())["validation_episodes"][0]
    items = np.flatnonzero(view.episode_of_item == episode)
    if not len(items) or max(frames) >= len(items):
        raise ValueError(f"episode {episode} has {len(items)} frames; asked for {max(frames)}")
    batch = pre(view.batch(torch.from_numpy(items[frames])))
    encoder = policy.vision.encoders[key.replace(".", "_")]
    with torch.no_grad():
        crops, attention = camera_maps(encoder, batch[key])
    sal = saliency(policy, batch, key)
    rows = []
    for i, frame in enumerate(frames):
        h, w = crops[i].shape[:2]
        att = functional.interpolate(
            torch.from_numpy(attention[i : i + 1].sum(1, keepdims=True)), size=(h, w),
            mode="bilinear", align_corners=True,
        )[0, 0].numpy()  # fmt: skip
        xy = keypoints_xy(attention[i : i + 1], (h, w))[0]
        row = {"frame": frame, "crop": crops[i], "attention": att, "saliency": sal[i], "xy": xy}
        rows.append(row)
    return rows, int(episode)


def summary(row: dict[str, Any]) -> str:
    """The frame's keypoint spread and the saliency's share in the attended pixels."""
    h, w = row["crop"].shape[:2]
    centre = np.array([(w - 1) / 2, (h - 1) / 2])
    spread = float(np.linalg.norm(row["xy"] - centre, axis=-1).mean())
    top = row["attention"] >= np.quantile(row["attention"], 0.9)
    share = float(row["saliency"][top].sum() / max(row["saliency"].sum(), 1e-12))
    return (
        f"frame {row['frame']}: keypoints {spread:.1f} px from the centre on average; "
        f"saliency in the attended 10 %: {share:.0%}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a camera run (ec2c-gym train --obs images)")
    parser.add_argument("--dataset", type=Path, required=True, help="the recording it read")
    parser.add_argument("--out", type=Path, required=True, help="the picture (.png)")
    parser.add_argument("--camera", default="wrist", help="the camera to draw (default: wrist)")
    parser.add_argument("--episode", type=int, default=None, help="default: a validation episode")
    parser.add_argument("--frames", default="150,250,300,350", help="comma-separated frames")
    args = parser.parse_args()
    try:
        frames = [int(f) for f in args.frames.split(",")]
    except ValueError:
        parser.error(f"--frames must be comma-separated integers, got {args.frames!r}")
    if not frames or min(frames) < 0:
        parser.error(f"--frames must be frame indices >= 0, got {args.frames!r}")
    for name in ("train_settings.json", "split.json", "pretrained_model"):
        if not (args.run / name).exists():
            parser.error(f"{args.run} is not a training run: no {name}")
    torch.set_num_threads(1)
    try:
        rows, episode = keypoint_rows(args.run, args.dataset, args.camera, args.episode, frames)
    except ValueError as exc:
        parser.error(str(exc))
    draw(rows, args.out, f"{args.run.name}, {args.camera} camera, episode {episode}")
    for row in rows:
        print(summary(row))


if __name__ == "__main__":
    main()
