"""Camera policies: the frame cache, the camera encoder, training and evaluating from pixels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
pytest.importorskip("torch", reason="needs the lerobot extra")
import torch

from ec2c_gym.datasets.record import record
from ec2c_gym.datasets.training_view import TrainingView
from ec2c_gym.envs.registry import MICROWAVE, PLUG_CLEAR
from ec2c_gym.policies.checkpoint import CheckpointPolicy
from ec2c_gym.policies.evaluate import evaluate
from ec2c_gym.policies.spec import PolicySpec
from ec2c_gym.policies.train import TrainError, train
from ec2c_gym.policies.vision import CameraEncoder

pytestmark = pytest.mark.lerobot

ENV = PLUG_CLEAR
SIZE = (32, 40)


@pytest.fixture(scope="module")
def camera_data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("camera_policies") / "plug"
    record(ENV, 2, out, cameras=("wrist",), image_size=SIZE, progress=False)
    return out


def test_the_frame_cache_holds_the_rendered_frames_as_lerobot_decodes_them(camera_data):
    """One frame every 3 ticks is kept; at a rendered tick a batch equals LeRobot's own item,
    and a held tick reads the frame rendered before it."""
    view = TrainingView(camera_data, "EC2C", 1, 4, step=3, cameras=("wrist",), cache_frames=True)
    key = "observation.images.wrist"
    frames = view.frame_cache.frames[key]
    assert frames.dtype == torch.uint8 and tuple(frames.shape[1:]) == (3, *SIZE)
    lengths = np.bincount(view.episode_of_item)
    assert frames.shape[0] == sum(-(-int(n) // 3) for n in lengths if n)
    position = view.windows.position
    rendered = torch.nonzero(position % 3 == 0).flatten()[::25]
    cached = view.batch(rendered)[key]
    decoded = torch.stack([view.dataset[int(i)][key] for i in rendered])
    assert (cached - decoded).abs().max() <= 0.5 / 255 + 1e-6
    held = rendered[rendered + 2 < len(view)] + 2
    held = held[position[held] % 3 == 2]
    assert torch.equal(view.batch(held)[key], view.batch(held - 2)[key])


def test_the_encoder_crops_at_random_in_training_and_at_the_centre_otherwise():
    torch.manual_seed(0)
    enc = CameraEncoder((3, 32, 32), "conv", keypoints=8, crop=0.75)
    images = torch.rand(4, 3, 32, 32)
    enc.train()
    assert not torch.equal(enc._cropped(images), enc._cropped(images))
    enc.eval()
    centre = enc._cropped(images)
    assert torch.equal(centre, images[:, :, 4:28, 4:28]) and enc(images).shape == (4, 16)


def test_the_encoder_learns_where_a_bright_square_is():
    """From scratch, on one core, in a few hundred steps: the keypoints localise an object
    (the error falls below a fifth of the position's spread), which a policy needs of a plug."""
    torch.manual_seed(0)
    enc = CameraEncoder((3, 32, 32), "conv", keypoints=8, crop=1.0)
    head = torch.nn.Linear(16, 2)
    opt = torch.optim.Adam([*enc.parameters(), *head.parameters()], lr=3e-3)

    def batch(n: int) -> tuple[torch.Tensor, torch.Tensor]:
        pos = torch.randint(2, 26, (n, 2))
        images = torch.rand(n, 3, 32, 32) * 0.2
        for i, (r, c) in enumerate(pos.tolist()):
            images[i, :, r : r + 4, c : c + 4] = 1.0
        return images, (pos.float() - 14.0) / 7.0

    for _ in range(300):
        images, target = batch(32)
        loss = (head(enc(images)) - target).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    enc.eval()
    images, target = batch(256)
    with torch.no_grad():
        err = (head(enc(images)) - target).pow(2).mean().sqrt()
    assert err < 0.2 * target.std(), (float(err), float(target.std()))


def test_the_resnet_option_builds_with_group_norm():
    enc = CameraEncoder((3, 64, 64), "resnet18", keypoints=16, crop=0.9)
    norms = [m for m in enc.modules() if isinstance(m, torch.nn.GroupNorm)]
    assert norms and not any(isinstance(m, torch.nn.BatchNorm2d) for m in enc.modules())
    enc.eval()
    assert enc(torch.rand(2, 3, 64, 64)).shape == (2, 32)


@pytest.mark.parametrize("backbone", ["mlp", "act", "flow", "diffusion"])
def test_train_and_evaluate_from_pixels(camera_data, tmp_path, backbone):
    """The policy reads the wrist camera and no task state; evaluation makes the env with that
    camera only, at the recording's size and rate."""
    out = tmp_path / backbone
    result = train(
        camera_data,
        "EC2C",
        out,
        policy=backbone,
        obs="images",
        steps=6,
        eval_every=3,
        inpaint=backbone in ("flow", "diffusion"),
        progress=False,
    )
    assert result.steps == 6 and np.isfinite(result.best_val_loss)
    spec = PolicySpec.load(out / "pretrained_model")
    assert spec.cameras == ("wrist",) and spec.image_size == SIZE and spec.camera_every == 3
    config = json.loads((out / "pretrained_model" / "config.json").read_text())
    assert set(config["input_features"]) == {
        "observation.state",
        "observation.images.wrist",
        *(["observation.command_prefix"] if backbone in ("flow", "diffusion") else []),
    }
    assert spec.env_kwargs()["cameras"] == ("wrist",)
    mode = "inpaint" if backbone in ("flow", "diffusion") else "sync"
    summary = evaluate(out, episodes=1, mode=mode, progress=False)
    assert summary.success.n == 1


def test_a_camera_policy_refuses_an_observation_without_its_camera(camera_data, tmp_path):
    train(camera_data, "EC2C", tmp_path / "p", obs="images", steps=2, eval_every=2, progress=False)
    policy = CheckpointPolicy(tmp_path / "p" / "pretrained_model")
    obs = {"state": np.zeros(14, np.float32), "task_state": np.zeros(1, np.float32)}
    with pytest.raises(ValueError, match="camera 'wrist'"):
        policy.batch(obs)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--policy", "act", "--inpaint"], "inpainting is built into every backbone but ACT"),
        (["--vision-backbone", "vgg"], "invalid choice"),
        (["--aux-state", "1", "--policy", "flow"], "aux_state is a camera MLP's loss"),
        (["--aux-state", "-1"], "aux_state must be a weight in [0, 100]"),
    ],
)
def test_bad_camera_training_requests_exit_2_with_one_line(camera_data, tmp_path, extra, needle):
    cli = [sys.executable, "-m", "ec2c_gym.cli", "train", "--dataset", str(camera_data)]
    args = [*cli, "--io", "EC2C", "--obs", "images", "--out", str(tmp_path / "x"), *extra]
    result = subprocess.run(args, capture_output=True, text=True)
    assert result.returncode == 2, result.stderr[-500:]
    assert needle in result.stderr.strip().splitlines()[-1]


def test_pixels_need_a_recording_with_cameras(tmp_path):
    data = tmp_path / "state_only"
    record(ENV, 1, data, progress=False)
    cli = [sys.executable, "-m", "ec2c_gym.cli", "train", "--dataset", str(data), "--io", "EC2C"]
    result = subprocess.run(
        [*cli, "--obs", "images", "--out", str(tmp_path / "x")], capture_output=True, text=True
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs a recording made with --cameras" in lines[0]


def test_the_studies_record_cameras_and_train_camera_policies_with_obs_images():
    """``reproduce --obs images``: every task's demonstrations carry its cameras (the
    Microwave's three streams), every policy reads them, and Table 5 gets its visual cells."""
    from ec2c_gym.studies.tables import TABLES, Budget

    budget = Budget(obs="images")
    for name, build in TABLES.items():
        for trial in build(budget).trials():
            demos = trial.policy.demos
            parts = demos.parts or (demos,)
            assert all(p.cameras for p in parts), name
            assert trial.policy.obs == "images"
    table = TABLES["payload_generalization"](budget)
    assert table.columns == ("A1 -> A1", "A1 -> B2", "B2 -> B2", "A1 B2 -> A2", "A1 A2 B2 -> A2")
    a1b2 = table.rows[1].cells[3].trial
    assert [dict(p.env_kwargs).get("visual_condition") for p in a1b2.policy.demos.parts] == [
        None,
        "A2",
    ]
    assert a1b2.eval_kwargs == {"payload_mass": 0.0, "visual_condition": "A2"}
    microwave = table.rows[0].cells[0].trial.policy.demos
    assert microwave.cameras == ("head", "left/wrist", "right/wrist")
    # The task-state tables keep their cells (and so their caches).
    state = TABLES["payload_generalization"](Budget())
    assert state.columns[1] == "A -> B" and not state.rows[0].cells[0].trial.policy.demos.cameras


def test_a_study_cell_with_camera_policies_runs(tmp_path):
    """One cell through the studies' cache: the Microwave recorded with its three cameras
    (``left/wrist`` stored as the feature ``observation.images.left.wrist``), a camera policy
    trained and evaluated in scene 2."""
    from ec2c_gym.studies.cells import Cache, Demos, Policy, Trial, kwargs

    demos = Demos(MICROWAVE, 2, cameras=("head", "left/wrist", "right/wrist"))
    policy = Policy(demos, "EC2C", steps=4, obs="images")
    trial = Trial(policy, episodes=1, env_kwargs=kwargs(visual_condition="A2"))
    summary = Cache(tmp_path).trial(trial)
    assert summary["success"]["n"] == 1
    spec = PolicySpec.load(policy.folder(tmp_path) / "pretrained_model")
    assert spec.cameras == ("head", "left/wrist", "right/wrist")
    info = json.loads((demos.folder(tmp_path) / "meta" / "info.json").read_text())
    assert "observation.images.left.wrist" in info["features"]


def test_diffusion_reads_the_cameras_through_the_chosen_encoder(camera_data):
    from ec2c_gym.policies.backbones import build_config, policy_class

    view = TrainingView(camera_data, "EC2C", 1, 32, step=3, cameras=("wrist",))
    conv = build_config("diffusion", view, 1, 10, "conv")
    model = policy_class(conv)(conv).diffusion
    assert isinstance(model.rgb_encoder, CameraEncoder)
    assert conv.normalization_mapping["VISUAL"].value == "IDENTITY"
    resnet = build_config("diffusion", view, 1, 10, "resnet18")
    model = policy_class(resnet)(resnet).diffusion
    assert not isinstance(model.rgb_encoder, CameraEncoder)
    assert resnet.crop_shape == (29, 36) and resnet.use_group_norm
    assert any(isinstance(m, torch.nn.GroupNorm) for m in model.rgb_encoder.modules())


def test_act_reads_the_cameras_through_the_project_trunk(camera_data):
    """With cameras, ACT is ``vision_act``: LeRobot's ACT with its ResNet replaced by the chosen
    trunk, the trunk trained at ACT's main rate, the frames left unnormalised for it."""
    from ec2c_gym.policies.backbones import build_config, policy_class
    from ec2c_gym.policies.vision import CameraTrunk
    from ec2c_gym.policies.vision_act import VisionACTConfig

    view = TrainingView(camera_data, "EC2C", 1, 30, step=3, cameras=("wrist",))
    for trunk, norm in (("conv", torch.nn.ReLU), ("resnet18", torch.nn.GroupNorm)):
        config = build_config("act", view, 1, 0, trunk)
        assert config.type == "vision_act" and config.camera_trunk == trunk
        assert config.optimizer_lr_backbone == config.optimizer_lr
        assert config.normalization_mapping["VISUAL"].value == "IDENTITY"
        policy = policy_class(config)(config)
        backbone = policy.model.backbone.trunk
        assert isinstance(backbone, CameraTrunk)
        maps = policy.model.backbone(torch.rand(2, 3, *SIZE))["feature_map"]
        assert maps.shape[-2:] == (1, 2)  # LeRobot's ResNet grid of a 29 x 36 crop
        assert any(isinstance(m, norm) for m in backbone.modules())
        assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in policy.modules())
        policy.eval()
        batch = {
            "observation.state": torch.zeros(2, 14),
            "observation.images.wrist": torch.rand(2, 3, *SIZE),
        }
        action = view.output_features["action"].shape[-1]
        assert policy.predict_action_chunk(batch).shape == (2, 30, action)
    with pytest.raises(ValueError, match="camera_trunk must be one of"):
        VisionACTConfig(camera_trunk="vgg")


def test_the_table_cells_script_runs_chosen_cells_on_the_study_cache(tmp_path):
    """tools/run_table_cells.py, quick: Wipe's two EC2C camera cells of training seed 1 (one
    trial) run through the study's cache, where the whole table would find them, and no seed-0
    cell; a malformed --seeds or an unknown --columns exits 2."""
    from ec2c_gym.studies.cells import Cache
    from ec2c_gym.studies.tables import TABLES, Budget

    script = Path(__file__).parents[1] / "tools" / "run_table_cells.py"
    args = [sys.executable, str(script), "main_results", "--out", str(tmp_path), "--quick"]
    args += ["--obs", "images", "--ios", "EC2C", "--tasks", "Wipe", "--seeds", "1"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-1000:]
    lines = [line.split(" | ") for line in out.stdout.splitlines() if line.startswith("EC2C |")]
    assert [line[1:3] for line in lines] == [
        ["Wipe strict", "seed 1"],
        ["Wipe effective", "seed 1"],
    ]
    assert all(line[3].endswith("/2") for line in lines)
    table = TABLES["main_results"](Budget(quick=True, obs="images"))
    seed1 = table.with_seed(1)
    cells = list(zip(table.rows[2].cells, seed1.rows[2].cells, strict=True))
    seed0_wipe, seed1_wipe = next(p for p in cells if "Wipe" in p[0].trial.policy.demos.env_id)
    cache = Cache(tmp_path)
    assert cache.has(seed1_wipe.trial) and not cache.has(seed0_wipe.trial)
    bad = subprocess.run([*args[:-1], "1,x"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--seeds must be comma-separated integers" in bad.stderr
    bad = subprocess.run([*args, "--columns", "T_obs = 9"], capture_output=True, text=True,
                         timeout=60)  # fmt: skip
    assert bad.returncode == 2 and "main_results has no column 'T_obs = 9'" in bad.stderr


def test_the_auxiliary_head_learns_the_task_state_in_training_only(camera_data, tmp_path):
    """``aux_state``: the view hands out the normalised task state, not as an input; training
    moves the head and lowers its error; the validation loss is the chunk's alone; the
    checkpoint evaluates without the target; the task-state policy refuses the option."""
    view = TrainingView(camera_data, "EC2C", 1, 4, step=3, cameras=("wrist",), aux_state=True)
    batch = view.batch(torch.arange(64))
    target = batch["observation.aux_task_state"]
    assert target.shape == (64, view.aux_stats["mean"].shape[0])
    assert "observation.environment_state" not in view.input_features
    assert abs(float(target.mean())) < 1.0
    run = tmp_path / "aux"
    train(camera_data, "EC2C", run, obs="images", steps=150, eval_every=150, aux_state=1.0,
          progress=False)  # fmt: skip
    policy = CheckpointPolicy(run / "pretrained_model").policy
    assert policy.aux is not None and policy.config.aux_state_dim == target.shape[1]
    view = TrainingView(camera_data, "EC2C", 1, policy.config.horizon, step=3,
                        cameras=("wrist",), aux_state=True, relative_targets=True,
                        flatten_history=True)  # fmt: skip
    held_out = json.loads((run / "split.json").read_text())["validation_episodes"]
    trained_on = np.flatnonzero(~np.isin(view.episode_of_item, held_out))[::8][:64]
    batch = view.batch(torch.as_tensor(trained_on))
    batch = {k: v for k, v in batch.items() if k != "episode_index"}
    pre = CheckpointPolicy(run / "pretrained_model").pre
    normalised = pre(batch)
    policy.train()
    _, info = policy.forward(normalised)
    policy.eval()
    _, val = policy.forward(normalised)
    assert "aux_mse" in info and "aux_mse" not in val
    torch.manual_seed(0)  # the training's own initialisation
    start = type(policy)(policy.config)
    start.eval()
    with torch.no_grad():
        target = normalised["observation.aux_task_state"]
        trained = (policy.aux(policy.vision(normalised)) - target).pow(2).mean()
        untrained = (start.aux(start.vision(normalised)) - target).pow(2).mean()
    assert trained < 0.8 * untrained, (float(trained), float(untrained))
    assert evaluate(run, episodes=1, progress=False, device="cpu").success.n == 1
    with pytest.raises(TrainError, match="camera MLP"):
        train(camera_data, "EC2C", tmp_path / "state", steps=2, aux_state=1.0, progress=False)


def test_keypoints_are_the_softmax_s_expected_pixel_position():
    """tools/camera_keypoints.py: a map whose softmax is all at one cell puts its keypoint on
    that cell's pixel; one spread evenly, at the crop's centre."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from camera_keypoints import keypoints_xy

    attention = np.zeros((1, 2, 5, 9))
    attention[0, 0, 1, 6] = 1.0
    attention[0, 1] = 1.0 / 45
    xy = keypoints_xy(attention, (41, 81))
    np.testing.assert_allclose(xy[0, 0], [6 / 8 * 80, 1 / 4 * 40])
    np.testing.assert_allclose(xy[0, 1], [40.0, 20.0])


def test_the_keypoint_picture_of_a_camera_run(camera_data, tmp_path):
    """tools/camera_keypoints.py on a camera MLP: a picture and one line a frame, the
    saliency's share a percentage; a camera the run does not read, a frame past the episode
    and a task-state run are usage errors."""
    from conftest import run_script

    run = tmp_path / "run"
    train(camera_data, "EC2C", run, obs="images", steps=2, eval_every=2, progress=False)
    out = tmp_path / "kp.png"
    proc = run_script("tools/camera_keypoints.py", str(run), "--dataset", str(camera_data),
                      "--out", str(out), "--frames", "0,30")  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = [x for x in proc.stdout.splitlines() if x.startswith("frame ")]
    assert [x.split(":")[0] for x in lines] == ["frame 0", "frame 30"]
    for line in lines:
        assert 0 <= int(line.rsplit(": ", 1)[1].rstrip("%")) <= 100
    state_run = tmp_path / "state"
    train(camera_data, "EC2C", state_run, steps=2, eval_every=2, progress=False)
    for run_dir, extra in ((run, ["--camera", "head"]), (run, ["--frames", "100000"]),
                           (state_run, [])):  # fmt: skip
        bad = run_script("tools/camera_keypoints.py", str(run_dir), "--dataset",
                         str(camera_data), "--out", str(tmp_path / "bad.png"), *extra)  # fmt: skip
        assert bad.returncode == 2 and "error:" in bad.stderr.strip().splitlines()[-1]
        assert not (tmp_path / "bad.png").exists()


def test_a_camera_policy_evaluates_on_the_vector_env_as_on_one_env(camera_data, tmp_path):
    """``evaluate(num_envs=2)`` of a camera policy: the vector env renders each row as its
    single env does (``tests/test_vector.py``), so every seed's outcome and length are the
    serial ones (the batched network rounds in float32's last bits: not the jerk to the bit)."""
    run = tmp_path / "run"
    train(camera_data, "EC2C", run, obs="images", steps=2, eval_every=2, progress=False)
    serial = evaluate(run, episodes=3, progress=False, out=tmp_path / "one")
    vector = evaluate(run, episodes=3, progress=False, num_envs=2, out=tmp_path / "two")
    one, two = (
        json.loads((tmp_path / n / "eval.json").read_text())["reports"] for n in ("one", "two")
    )
    assert vector.seeds == serial.seeds
    for a, b in zip(one, two, strict=True):
        assert (a["seed"], a["success"], a["steps"], a["stages"]) == (
            b["seed"], b["success"], b["steps"], b["stages"]
        )  # fmt: skip
