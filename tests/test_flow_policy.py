"""The flow-matching chunk policy (``flow_chunk``) on synthetic data: it samples the modes of a
multimodal chunk distribution that a regressor averages, inpaints the committed prefix, and
rejects bad settings by name."""

from __future__ import annotations

import pytest

pytest.importorskip("torch", reason="needs the lerobot extra")
import torch

from ec2c_gym.policies import ChunkMLPConfig, ChunkMLPPolicy, FlowChunkConfig, FlowChunkPolicy
from ec2c_gym.policies.prefix import MASK_KEY, PREFIX_KEY

pytestmark = pytest.mark.lerobot

H, D = 6, 2


def _features(inpaint: bool) -> dict:
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (3,))}
    if inpaint:
        inputs[PREFIX_KEY] = PolicyFeature(FeatureType.STATE, (D,))
    return {
        "input_features": inputs,
        "output_features": {"action": PolicyFeature(FeatureType.ACTION, (D,))},
        "device": "cpu",
    }


def _fit(policy, batches: int, make_batch) -> None:
    optim = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    policy.train()
    for _ in range(batches):
        loss, _ = policy(make_batch())
        optim.zero_grad()
        loss.backward()
        optim.step()


def _bimodal(n: int = 128) -> dict:
    """One observation, two demonstrated chunks: every row +1 or every row -1."""
    sign = torch.randint(0, 2, (n, 1, 1)).float() * 2 - 1
    return {
        "observation.state": torch.zeros(n, 3),
        "action": sign.expand(n, H, D).clone(),
        "action_is_pad": torch.zeros(n, H, dtype=torch.bool),
    }


def test_the_flow_samples_both_modes_where_the_regressor_averages_them():
    torch.manual_seed(0)
    small = {"horizon": H, "n_action_steps": H, **_features(False)}
    flow = FlowChunkPolicy(FlowChunkConfig(hidden_dim=64, n_blocks=2, **small))
    mlp = ChunkMLPPolicy(ChunkMLPConfig(hidden_dims=(64, 64), **small))
    for policy in (flow, mlp):
        _fit(policy, 400, _bimodal)
    obs = {"observation.state": torch.zeros(256, 3)}
    means = flow.predict_action_chunk(obs).mean(dim=(1, 2))
    upper, lower = (means > 0.5).float().mean(), (means < -0.5).float().mean()
    assert upper > 0.25 and lower > 0.25 and upper + lower > 0.9, (upper, lower)
    assert mlp.predict_action_chunk(obs).abs().max() < 0.5  # the mean of the two


def test_the_chunk_starts_with_the_committed_prefix_and_continues_it():
    torch.manual_seed(0)
    config = FlowChunkConfig(
        horizon=H, n_action_steps=H, hidden_dim=64, n_blocks=2, inpaint_k_max=3, **_features(True)
    )
    policy = FlowChunkPolicy(config)

    def batch(n: int = 128) -> dict:
        out = _bimodal(n)
        committed = torch.randint(0, 4, (n,))
        mask = (torch.arange(H)[None, :] < committed[:, None]).float()
        out[PREFIX_KEY], out[MASK_KEY] = out["action"] * mask[..., None], mask
        return out

    _fit(policy, 400, batch)
    mask = torch.zeros(64, H)
    mask[:, :2] = 1.0
    prefix = torch.zeros(64, H, D)
    prefix[:32, :2], prefix[32:, :2] = 1.0, -1.0
    obs = {"observation.state": torch.zeros(64, 3), PREFIX_KEY: prefix, MASK_KEY: mask}
    chunk = policy.predict_action_chunk(obs)
    torch.testing.assert_close(chunk[:, :2], prefix[:, :2], rtol=0, atol=0)
    rest = chunk[:, 2:].mean(dim=(1, 2))
    assert (rest[:32] > 0.5).float().mean() > 0.8 and (rest[32:] < -0.5).float().mean() > 0.8
    with pytest.raises(ValueError, match="command_prefix"):
        policy.predict_action_chunk({"observation.state": torch.zeros(1, 3)})


def test_the_same_noise_gives_the_same_chunk():
    policy = FlowChunkPolicy(FlowChunkConfig(horizon=H, n_action_steps=H, **_features(False)))
    obs = {"observation.state": torch.randn(2, 3)}
    noise = torch.randn(2, H, D)
    a, b = policy.predict_action_chunk(obs, noise=noise), policy.predict_action_chunk(obs, noise)
    assert a.shape == (2, H, D) and torch.equal(a, b)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("n_blocks", 0, "n_blocks"),
        ("num_inference_steps", 0, "num_inference_steps"),
        ("time_embed_dim", 7, "time_embed_dim"),
        ("time_beta", (1.5, 0.0), "time_beta"),
        ("inpaint_k_max", -1, "inpaint_k_max"),
        ("n_action_steps", 40, "n_action_steps"),
        ("n_obs_steps", 2, "flatten the history"),
    ],
)
def test_bad_settings_are_rejected_by_name(key, value, match):
    with pytest.raises(ValueError, match=match):
        FlowChunkConfig(**{key: value}, **_features(False))
