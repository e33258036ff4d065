"""The live viewer's pace: frames drawn per second, the real-time factor, the time a frame's
sync takes, and the input-to-command latency, for a scripted device driving an env for a few
seconds in MuJoCo's passive viewer. Needs a display; headless: ``xvfb-run -a -s "-screen 0
1024x768x24" python benchmarks/bench_teleop.py``. Prints one line per measurement.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import ec2c_gym  # noqa: F401
from ec2c_gym.datasets.simulate import simulate_episode
from ec2c_gym.teleop.devices import ScriptedDevice
from ec2c_gym.teleop.live import EndOnRequest, LiveOperator, Viewer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="EC2C-PlugClear-v8")
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    # A step of the twist at 1 s: the tick whose command first moves is the input's latency.
    script = [{"t": 0.0}, {"t": 1.0, "twist": [0.5, 0, 0, 0, 0, 0]}]
    script.append({"t": args.seconds, "events": ["save"]})
    env = gym.make(args.env, obs_mode="EC", obs_history=1)
    op = LiveOperator(ScriptedDevice(script))
    view = Viewer(env, op)
    commands: list[np.ndarray] = []

    def watch(obs, info, action, next_obs, next_info):
        commands.append(np.asarray(action)[0])
        view(obs, info, action, next_obs, next_info)

    start = time.perf_counter()
    simulate_episode(EndOnRequest(env, op), op, 0, watch=watch)
    wall = time.perf_counter() - start
    view.close()
    frames, lags = np.array(view.frames), np.array(view.lags) * 1000
    ticks = len(commands)
    moved = int(np.flatnonzero(np.diff(commands) != 0)[0]) + 1
    print(f"env {args.env}, {ticks} ticks ({ticks / 60:.2f} s of episode) in {wall:.2f} s wall")
    print(f"drawn: {(len(frames) - 1) / (frames[-1] - frames[0]):.1f} frames/s")
    print(f"real-time factor: {(ticks / 60) / wall:.2f} (episode time over wall time)")
    p95 = np.percentile(lags, 95)
    print(f"sync: mean {lags.mean():.1f} ms, p95 {p95:.1f} ms, max {lags.max():.1f} ms")
    print(f"input to command: the twist read at tick 60 moved the command of tick {moved}")
    print(f"frames drawn: {len(frames)} of {ticks} ticks")


if __name__ == "__main__":
    main()
