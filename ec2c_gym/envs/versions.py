"""The env ids' version history: the changes every task shares, and each env docstring's section."""

from __future__ import annotations

import textwrap

#: The changes every task shares, newest first; each env's docstring ends with them.
SHARED_HISTORY: dict[str, str] = {
    "v7": "hidden contact variation: every episode draws the physics that decides when and how "
    "deep contact happens and that the observation does not report (each arm's servo gain and "
    "gravity-compensation error, and the task's frictions, stiffnesses, contact offsets and "
    "masses without a cue of their own; see Hidden Variation), scaled by "
    "``contact_variation`` (default 1; 0 is v6's physics). The draws come last in the reset, "
    "so a seed's scene and observation noise are as in v6. ``render()`` defaults to the "
    "task's overview camera (Toss: ``toss_overview``, which shows the bin).",
    "v6": "the task state ends with the gripper as each camera sees it: every arm's TCP that "
    "the camera sees, with the camera's calibration error and jitter (three entries an arm "
    "and camera, kind ``h``), so that an observer can cancel the calibration near the hand as "
    "a camera policy does (``Task.perceived``); the observation-only operators read their "
    "beliefs through it. Physics, rewards and the meaning of the earlier entries of the task "
    "state are as in v5; a seed's scene is too, its observation noise is not (the jitter "
    "table is wider, and the calibration is drawn after it).",
    "v5": "the arm's drives: each joint's servo is a MuJoCo ``dcmotor`` with the motors' "
    "reflected rotor inertia (armature 0.032 kg m^2 on joints 1-3, 0.0018 on joints 4-6; was "
    "0.01), the driver's velocity limit as a torque-speed envelope at the rated joint speeds "
    "and a 1 ms torque lag; the gains and torque limits are as in v4. Joints no longer outrun "
    "their rated speeds under random commands (the base joint reached 3.5x). The task state's "
    "camera model is per camera: a per-episode calibration error of each camera (a rotation "
    "and translation of its believed pose) moves everything it sees together, plus per-frame "
    "jitter per entry (see ``ec2c_gym.tasks.perception``); a seed's scene is as before, its "
    "observation noise and drawn payload are not. Rewards are as in v4.",
    "v4": "the table's render grid is 5 cm (was 1 cm): a 96 x 96 frame renders in about 1.1 ms "
    "instead of 3 ms on a software renderer, and camera pixels differ from v3's by at most a "
    "few intensity levels where the light falls on the table; physics, state observations, "
    "rewards and the operators are as in v3. Later v4 builds run the per-tick task hooks "
    "compiled (one call per step for one env or N): observations, stages, terminations and "
    "the wrench are bit for bit those of the first v4 build, and the reward terms that "
    "measure a distance may differ from it in the last bit (at most 7e-16).",
    "v3": "dense staged rewards for learning: the task's reward terms (see Rewards) weighed by "
    "``reward_weights`` (or ``sparse_reward=True``: success only), each weighted term in "
    "``info['reward_<term>']``; physics, observations and the operators are as in v2.",
    "v2": "the joint encoders: E is the forward kinematics of quantised, noisy arm-joint readings "
    "(``encoder_resolution``, ``encoder_noise``); the task state's noise is a camera model "
    "(per-frame jitter and a per-episode bias per kind of entry, ``perception='exact'`` for the "
    "true values; both drawn after the scene, so a seed's scene is as in v1); the "
    "operators' human model varies the lift and the wrist; ``info['tcp_position']``, the true "
    "TCP position.",
    "v1": "the shared task layer: the task-state noise is drawn by the driver after the scene (so "
    "a seed's noise differs from v0), object masses set from the nominal model with their "
    "inertia (Microwave's object inertia now scales with its mass), unknown or malformed "
    "``reset`` options raise, per-episode controller options, ``payload_range``, "
    "``camera_every``, ``get_state`` / ``set_state``; the servo's joint velocity limits (the ARX "
    "SDK's 4-5 rad/s, rate-limited joint targets).",
    "v0": "initial release.",
}


def version_history(**task_changes: str) -> str:
    """An env docstring's ``## Version History``: :data:`SHARED_HISTORY` plus the task's own
    changes per version (``v1="only a carried box is placed."``); a version past the shared
    ones is the task's alone (``v8="..."``, the task's entry in ``TASK_VERSIONS``)."""
    newest = int(next(iter(SHARED_HISTORY))[1:])
    own = {v for v in task_changes if v not in SHARED_HISTORY}
    bad = sorted(v for v in own if not (v[:1] == "v" and v[1:].isdigit() and int(v[1:]) > newest))
    if bad:
        raise ValueError(f"unknown versions {bad}")
    entries = [(v, task_changes[v]) for v in sorted(own, key=lambda v: -int(v[1:]))]
    for version, text in SHARED_HISTORY.items():
        extra = task_changes.get(version)
        entries.append((version, f"{text[:-1]}; {extra}" if extra else text))
    lines = ["", "", "    ## Version History"]
    for version, entry in entries:
        lines.append(
            textwrap.fill(
                entry, 96, initial_indent=f"    * {version}: ", subsequent_indent="      "
            )
        )
    return "\n".join(lines) + "\n    "
