"""When a camera first has a point of the scene in its field of view, along recorded episodes.

Replays each chosen episode of a recording (its seed, then its recorded commands: the float32
commands replay an episode closely, exactly at first, to about 1e-7 through contact) and prints
the first frame at which the mean of the named MJCF sites lies inside the camera's field of
view (in front of it, within its vertical field of view on both image axes; square images), and
the share of the episode's frames that hold it. Nothing is rendered: occlusion is not counted.

    python tools/camera_sight.py DATA --camera wrist --sites hole_neg_x,hole_pos_x
        [--episodes 105,6,168]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pandas as pd

import ec2c_gym  # noqa: F401  (registers the ids)


def in_view(data: mujoco.MjData, cam: int, fovy_deg: float, point: np.ndarray) -> bool:
    """Whether ``point`` (world, m) is in front of camera ``cam`` and inside its field."""
    local = data.cam_xmat[cam].reshape(3, 3).T @ (point - data.cam_xpos[cam])
    if local[2] >= 0.0:  # MuJoCo's cameras look along their -z
        return False
    limit = np.tan(np.radians(fovy_deg) / 2.0)
    return bool(abs(local[0] / -local[2]) < limit and abs(local[1] / -local[2]) < limit)


def sight(root: Path, camera: str, sites: list[str], episodes: list[int]) -> list[tuple]:
    """``(episode, seed, frames, first frame in view or None, share of frames in view)``."""
    metas = [json.loads(line) for line in (root / "meta" / "ec2c_episodes.jsonl").open()]
    frames = pd.concat(pd.read_parquet(f) for f in sorted((root / "data").rglob("*.parquet")))
    out = []
    for ep in episodes:
        if not 0 <= ep < len(metas):
            raise ValueError(f"episode {ep} is not in the recording ({len(metas)} episodes)")
        meta = metas[ep]
        actions = np.stack(frames[frames.episode_index == ep]["action"].to_numpy())
        env = gym.make(meta["env_id"], obs_mode="EC")
        env.reset(seed=meta["seed"])
        m, d = env.unwrapped.model, env.unwrapped.data
        cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in sites]
        if cam < 0 or min(ids) < 0:
            env.close()
            raise ValueError(f"{meta['env_id']} has no camera {camera!r} or no site of {sites}")
        seen = []
        for action in actions:
            seen.append(in_view(d, cam, float(m.cam_fovy[cam]), d.site_xpos[ids].mean(axis=0)))
            env.step(action)
        env.close()
        first = int(np.argmax(seen)) if any(seen) else None
        out.append((ep, meta["seed"], len(actions), first, float(np.mean(seen))))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("data", type=Path, help="a recording (ec2c-gym record)")
    parser.add_argument("--camera", default="wrist")
    parser.add_argument("--sites", required=True, help="comma-separated MJCF site names")
    parser.add_argument("--episodes", default="0,1,2,3,4", help="comma-separated indices")
    args = parser.parse_args()
    try:
        episodes = [int(e) for e in args.episodes.split(",")]
    except ValueError:
        parser.error(f"--episodes must be comma-separated integers, got {args.episodes!r}")
    if not (args.data / "meta" / "ec2c_episodes.jsonl").is_file():
        parser.error(f"{args.data} is not a recording: no meta/ec2c_episodes.jsonl")
    try:
        rows = sight(args.data, args.camera, args.sites.split(","), episodes)
    except ValueError as exc:  # a name the scene lacks, an episode the recording lacks
        parser.error(str(exc))
    for ep, seed, n, first, share in rows:
        print(f"episode {ep} (seed {seed}): {n} frames, first in view {first}, share {share:.2f}")
    firsts = [r[3] for r in rows if r[3] is not None]
    if firsts:
        print(f"first in view: median {np.median(firsts):.0f}, {min(firsts)}-{max(firsts)}")


if __name__ == "__main__":
    main()
