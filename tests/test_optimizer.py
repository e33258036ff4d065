"""The fused AdamW preset: torch's fused kernel where the device has one, the same update as
LeRobot's AdamW preset to float32 rounding, registered with LeRobot, and resuming a state saved
by the default implementation."""

from __future__ import annotations

import re

import pytest

pytest.importorskip("lerobot", reason="needs the lerobot extra")
import torch
from conftest import run_script
from lerobot.optim.optimizers import AdamWConfig, OptimizerConfig

from ec2c_gym.datasets.record import record
from ec2c_gym.envs.registry import PLUG_CLEAR
from ec2c_gym.policies.optimizer import FusedAdamWConfig, fused_supported

pytestmark = pytest.mark.lerobot

SETTINGS = {"lr": 3e-3, "weight_decay": 1e-2}


def _params(seed: int = 0) -> list[torch.nn.Parameter]:
    gen = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(shape, generator=gen)) for shape in ((7, 5), (5,))]


def _descend(config: OptimizerConfig, steps: int) -> list[torch.Tensor]:
    """The parameters after ``steps`` updates on the same gradient sequence."""
    params, gen = _params(), torch.Generator().manual_seed(1)
    opt = config.build(iter(params))  # a policy hands a generator
    for _ in range(steps):
        for p in params:
            p.grad = torch.randn(p.shape, generator=gen)
        opt.step()
    return [p.detach() for p in params]


def test_it_is_fused_on_the_cpu_and_agrees_with_the_default_update():
    opt = FusedAdamWConfig(**SETTINGS).build(_params())
    assert opt.defaults["fused"] is True
    assert AdamWConfig(**SETTINGS).build(_params()).defaults["fused"] is None
    fused = _descend(FusedAdamWConfig(**SETTINGS), 200)
    default = _descend(AdamWConfig(**SETTINGS), 200)
    start = _params()
    for f, d, s in zip(fused, default, start, strict=True):
        assert (f - s).abs().max() > 0.005  # both moved
        torch.testing.assert_close(f, d, rtol=1e-5, atol=1e-5)


def test_without_a_fused_kernel_it_is_torch_s_default():
    assert not fused_supported([])
    assert not fused_supported([torch.zeros(3, dtype=torch.int64)])
    assert fused_supported([{"params": [torch.zeros(3)]}])
    params = [torch.nn.Parameter(torch.zeros(3, dtype=torch.float64, device="meta"))]
    assert FusedAdamWConfig(**SETTINGS).build(params).defaults["fused"] is None
    groups = [{"params": iter(_params())}, {"params": iter(_params(1)), "lr": 1e-5}]
    opt = FusedAdamWConfig(**SETTINGS).build(groups)  # LeRobot's ACT hands groups
    assert opt.defaults["fused"] is True and [len(g["params"]) for g in opt.param_groups] == [2, 2]


def test_the_backbones_use_it_and_lerobot_decodes_it_by_name():
    from ec2c_gym.policies.chunk_mlp.configuration_chunk_mlp import ChunkMLPConfig
    from ec2c_gym.policies.flow_chunk.configuration_flow_chunk import FlowChunkConfig
    from ec2c_gym.policies.vision_act.configuration_vision_act import VisionACTConfig

    for config in (ChunkMLPConfig(), FlowChunkConfig(), VisionACTConfig()):
        preset = config.get_optimizer_preset()
        assert type(preset) is FusedAdamWConfig and preset.lr == config.optimizer_lr
    assert OptimizerConfig.get_choice_class("adamw_fused") is FusedAdamWConfig
    assert FusedAdamWConfig().type == "adamw_fused"


def test_a_state_saved_by_the_default_implementation_resumes_fused():
    params = _params()
    default = AdamWConfig(**SETTINGS).build(params)
    for p in params:
        p.grad = torch.ones_like(p)
    default.step()
    fused = FusedAdamWConfig(**SETTINGS).build(params)
    fused.load_state_dict(default.state_dict())
    fused.step()
    assert int(fused.state[params[0]]["step"]) == 2


@pytest.mark.parametrize("bad", [{"lr": -1.0}, {"betas": (1.5, 0.9)}])
def test_bad_settings_are_refused_as_torch_refuses_them(bad):
    with pytest.raises(ValueError, match="Invalid"):
        FusedAdamWConfig(**bad).build(_params())


@pytest.mark.slow
def test_the_optimizer_benchmark_times_both_on_each_backbone(tmp_path):
    """benchmarks/bench_optimizer.py, a few steps on a tiny recording: a line per backbone with
    both implementations' step times and their ratios."""
    record(PLUG_CLEAR, 2, tmp_path / "plug", progress=False)
    out = run_script("benchmarks/bench_optimizer.py", "--dataset", str(tmp_path / "plug"),
                     "--steps", "3")  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.strip().splitlines()
    assert [line.split(" ")[0] for line in lines] == ["mlp", "flow"]
    for line in lines:
        ratios = re.findall(r"\(([\d.]+)x\)", line)
        assert len(ratios) == 2 and all(float(r) > 0 for r in ratios), line
