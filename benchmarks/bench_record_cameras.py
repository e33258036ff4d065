"""Recording speed with a wrist camera: the codec, the camera rate, frames or video, the save.

Records ``--episodes`` PlugClear demonstrations (96 x 96 wrist camera unless said otherwise)
into a fresh folder per setting, in one run, and prints episodes per minute and the seconds a
kept episode spent being written, for:

* state only (no camera), the reference;
* the recorder's defaults: H.264 video, the camera at 20 frames a second, the batched save;
* the camera at 60 frames a second; LeRobot's default codec (AV1, libsvtav1);
* frames stored as images (PNG) in the Parquet files instead of a video;
* LeRobot's row-by-row image embedding instead of the batched save.

    python benchmarks/bench_record_cameras.py [--episodes 20] [--workers 2]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

ENV = "EC2C-PlugClear-v8"


def _as_images(features):
    return {k: {**f, "dtype": "image"} if f["dtype"] == "video" else f for k, f in features.items()}


def _run(label: str, out: Path, args: argparse.Namespace, **kwargs) -> None:
    parts = importlib.import_module("ec2c_gym.datasets.parts")
    rec = importlib.import_module("ec2c_gym.datasets.record")  # the module, not the function

    frames = kwargs.pop("frames", False)
    rows = kwargs.pop("rows", False)
    original = rec.dataset_features
    with contextlib.ExitStack() as stack:
        if frames:
            rec.dataset_features = lambda env: _as_images(original(env))
            stack.callback(setattr, rec, "dataset_features", original)
        if rows:
            saved = parts.batched_embedding
            parts.batched_embedding = contextlib.nullcontext
            stack.callback(setattr, parts, "batched_embedding", saved)
        shutil.rmtree(out, ignore_errors=True)
        t = time.perf_counter()
        summary = rec.record(
            ENV, args.episodes, out, workers=args.workers, progress=False, **kwargs
        )
        seconds = time.perf_counter() - t
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) / 1e6
    print(
        f"| {label} | {args.episodes / seconds * 60:.1f} | "
        f"{summary.write_seconds / max(1, summary.new_episodes):.2f} | {size:.1f} |",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--size", type=int, nargs=2, default=(96, 96), metavar=("H", "W"))
    args = parser.parse_args()
    wrist = {"cameras": ("wrist",), "image_size": tuple(args.size)}
    settings = [
        ("state only", {}),
        ("wrist, the defaults (H.264, 20 fps, batched save)", wrist),
        ("wrist at 60 fps", {**wrist, "camera_fps": 60}),
        ("wrist, AV1 (LeRobot's default codec)", {**wrist, "vcodec": "libsvtav1"}),
        ("wrist, frames as PNG in the Parquet files", {**wrist, "frames": True}),
        ("wrist, LeRobot's row-by-row embedding", {**wrist, "rows": True}),
    ]
    import lerobot.datasets.lerobot_dataset  # noqa: F401  (its import is not a recording's cost)

    print(f"{ENV}, {args.episodes} episodes a setting, {args.workers} simulation worker(s)")
    print("| setting | episodes/min | write s/episode | MB on disk |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, kwargs) in enumerate(settings):
            _run(label, Path(tmp) / f"r{i}", args, **kwargs)


if __name__ == "__main__":
    main()
