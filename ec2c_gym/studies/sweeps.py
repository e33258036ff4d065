"""Sweeps past the paper: where EC2C's advantage over E2C appears, grows and vanishes.

Each sweep is a :class:`~ec2c_gym.studies.tables.Table` whose columns are the values of one
parameter (``x_values``, plotted) and whose rows are I/O variants, with the same statistics as
the tables (held-out seeds, Wilson 95 % intervals, the paper's episode counts). Where the
parameter changes the system (the erase threshold, the belt speed, the servo gains, the
encoders, the operator), demonstrations are recorded, and policies trained, at each value;
where it is a deployment condition (a payload, the latency), one policy trained at the nominal
setting is evaluated at each value. ConveyorSort is the sweeps' task wherever the paper's
question is the mass cue (its EC2C advantage is the mismatch during the lift); the Wipe
threshold sweep asks what the 10 N default decides.

What each sweep is expected to find is data: dated entries in ``expected/<name>.md``
(:mod:`ec2c_gym.studies.expectations`), each written before the run it predicts.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from ec2c_gym.envs.registry import MICROWAVE, PLUG_BLIND, PLUG_CLEAR, REGISTRY
from ec2c_gym.operators.human import NO_VARIATION
from ec2c_gym.studies.cells import Demos, Policy, Trial, kwargs, short_name
from ec2c_gym.studies.tables import CONVEYOR, TOSS, WIPE, Budget, Cell, Row, Table

#: ConveyorSort's I/O variants: (label, I/O, trained with inpainting, executor mode).
CONVEYOR_ROWS = (
    ("E2C naive async", "E2C", False, "naive_async"),
    ("EC2C naive async", "EC2C", False, "naive_async"),
    ("EC2C inpainting", "EC2C", True, "inpaint"),
    ("C2C naive async", "C2C", False, "naive_async"),
)
#: The same without the inpainting row, for the sweeps that record and train at every value.
WITHOUT_INPAINTING = tuple(row for row in CONVEYOR_ROWS if not row[2])


def _conveyor_table(
    name: str,
    title: str,
    budget: Budget,
    x_values: tuple[float, ...],
    x_label: str,
    policy_at: object,
    trial_at: object = None,
    *,
    notes: str = "",
    rows: tuple[tuple[str, str, bool, str], ...] = CONVEYOR_ROWS,
) -> Table:
    """ConveyorSort success per I/O variant over ``x_values``.

    ``policy_at(x, io, inpaint)`` gives the policy for a value, ``trial_at(policy, mode, x)``
    its trial (default: 50 held-out episodes at 0.1 s latency in that mode).
    """
    n = budget.episodes(50)

    def default_trial(policy: Policy, mode: str, x: float) -> Trial:
        return Trial(policy, mode, episodes=n)

    make_trial = trial_at or default_trial
    table_rows = []
    for label, io, inpaint, mode in rows:
        cells = tuple(
            Cell(make_trial(policy_at(x, io, inpaint), mode, x))  # type: ignore[operator]
            for x in x_values
        )
        table_rows.append(Row(label, cells))
    columns = tuple(f"{x_label} {x:g}" for x in x_values)
    return Table(name, title, columns, tuple(table_rows), notes, x_values, x_label)


def _conveyor_policy(budget: Budget, demos: Demos, io: str, inpaint: bool, **changes) -> Policy:
    return replace(budget.policy(demos, io, 9, inpaint), **changes)


def sweep_belt_speed(budget: Budget) -> Table:
    speeds = (0.04, 0.06, 0.08, 0.10)

    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        demos = budget.demos(CONVEYOR, conveyor_speed=x)
        return _conveyor_policy(budget, demos, io, inpaint)

    return _conveyor_table(
        "sweep_belt_speed",
        "ConveyorSort success vs belt speed (m/s; demonstrations, training and evaluation at "
        "each speed)",
        budget,
        speeds,
        "belt m/s",
        policy_at,
        notes="The default 8 cm/s was chosen so that sync degrades.",
    )


def sweep_payload(budget: Budget) -> Table:
    payloads = (0.0, 0.25, 0.5, 0.75, 1.0)
    demos = budget.demos(CONVEYOR)

    def trial_at(policy: Policy, mode: str, x: float) -> Trial:
        return Trial(policy, mode, episodes=budget.episodes(50), env_kwargs=kwargs(payload_mass=x))

    return _conveyor_table(
        "sweep_payload",
        "ConveyorSort success vs an unseen wrist payload (kg; trained on the nominal arm)",
        budget,
        payloads,
        "payload kg",
        lambda x, io, inpaint: _conveyor_policy(budget, demos, io, inpaint),
        trial_at,
        notes=(
            "On ConveyorSort the payload confounds the very cue EC2C uses; the paper's payload "
            "table (Microwave) is `payload_generalization`."
        ),
    )


def sweep_latency(budget: Budget) -> Table:
    latencies = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    demos = budget.demos(CONVEYOR)

    def trial_at(policy: Policy, mode: str, x: float) -> Trial:
        return Trial(policy, mode, x, budget.episodes(50))

    return _conveyor_table(
        "sweep_latency",
        "ConveyorSort success vs inference latency (s)",
        budget,
        latencies,
        "latency s",
        lambda x, io, inpaint: _conveyor_policy(budget, demos, io, inpaint),
        trial_at,
        notes="Inpainting trains with committed prefixes of 0-10 model steps (0-0.5 s).",
    )


def sweep_gain(budget: Budget) -> Table:
    gains = (0.5, 0.75, 1.0, 1.5, 2.0)

    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        return _conveyor_policy(budget, budget.demos(CONVEYOR, gain_scale=x), io, inpaint)

    return _conveyor_table(
        "sweep_gain",
        "ConveyorSort success vs servo gain scale (kp and kv; demonstrations at each)",
        budget,
        gains,
        "gain x",
        policy_at,
        rows=WITHOUT_INPAINTING,
    )


ENCODERS: dict[float, dict[str, Any]] = {  # x (noise std, mrad) -> keywords
    0.0: {"encoder_noise": 0.0, "encoder_resolution": 0.0},
    0.38: {},
    1.52: {"encoder_noise": 0.00152, "encoder_resolution": 0.00152},
}


def sweep_encoders(budget: Budget) -> Table:
    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        demos = budget.demos(CONVEYOR, **ENCODERS[x])
        return _conveyor_policy(budget, demos, io, inpaint)

    return _conveyor_table(
        "sweep_encoders",
        "ConveyorSort success vs the encoders (noise std = quantisation step, mrad: exact, "
        "the default, 4x coarser; demonstrations at each)",
        budget,
        tuple(ENCODERS),
        "encoder mrad",
        policy_at,
        rows=WITHOUT_INPAINTING,
    )


def sweep_operator(budget: Budget) -> Table:

    variation = {0.0: kwargs(**NO_VARIATION), 1.0: ()}

    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        demos = replace(budget.demos(CONVEYOR), human=variation[x])
        return _conveyor_policy(budget, demos, io, inpaint)

    return _conveyor_table(
        "sweep_operator",
        "ConveyorSort success without (0) and with (1) the operator's per-episode lift and "
        "wrist variation in the demonstrations",
        budget,
        tuple(variation),
        "variation",
        policy_at,
        rows=WITHOUT_INPAINTING,
    )


def sweep_demos(budget: Budget) -> Table:
    counts = (25, 50, 100, 150)

    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        demos = budget.demos(CONVEYOR)
        demos = replace(demos, episodes=min(int(x), demos.episodes))
        return _conveyor_policy(budget, demos, io, inpaint)

    return _conveyor_table(
        "sweep_demos",
        "ConveyorSort success vs the number of demonstrations",
        budget,
        counts,
        "demos",
        policy_at,
        rows=WITHOUT_INPAINTING,
    )


#: The per-task demonstrations sweep: each count is a union of disjoint recordings, the parts
#: (size, first seed) below taken in order, so that every larger count holds every smaller
#: one's episodes and each recording is made once (seeds far from one another and from the
#: evaluation's 1,000,000).
DEMO_PARTS = ((50, 0), (50, 10_000), (100, 20_000), (200, 30_000), (400, 40_000))
#: The counts swept: 800 (every part) would be one more, left out for time.
DEMO_COUNTS = (50, 100, 200, 400)
#: The dynamic tasks, whose policies see 9 model steps of history (the dynamic-task table's).
_HISTORY_9 = (CONVEYOR, TOSS)


def _demos_up_to(budget: Budget, env_id: str, count: int) -> Demos:
    """The first parts of :data:`DEMO_PARTS` holding ``count`` episodes (quick: 2 a part)."""
    parts, total = [], 0
    for size, seed in DEMO_PARTS:
        if total >= count:
            break
        size = 2 if budget.quick else size
        parts.append(replace(budget.demos(env_id, seed=seed), episodes=size))
        total += size
    return parts[0] if len(parts) == 1 else Demos(env_id, parts=tuple(parts))


def sweep_demos_tasks(budget: Budget) -> Table:
    counts = (2, 4) if budget.quick else DEMO_COUNTS
    n = budget.episodes(30)
    rows = []
    for env_id in REGISTRY:
        history = 9 if env_id in _HISTORY_9 else 1
        cells = []
        for count in counts:
            demos = _demos_up_to(budget, env_id, count)
            policy = budget.policy(demos, "EC2C", history, inpaint=True)
            cells.append(Cell(Trial(policy, "inpaint", episodes=n)))
        rows.append(Row(env_id, tuple(cells)))
    return Table(
        "sweep_demos_tasks",
        "EC2C success vs the number of demonstrations, every task (inpainting at 0.1 s)",
        tuple(f"{c} demos" for c in counts),
        tuple(rows),
        notes=(
            "EC2C trained with the committed prefix (T_obs 9 on ConveyorSort and Toss, 1 "
            "elsewhere, as in the tables), evaluated in inpainting at 0.1 s on held-out seeds; "
            "the backbone is --policy's. The counts are nested unions of disjoint recordings "
            "(DEMO_PARTS). Read against the ceilings' observed chunked inpaint column."
        ),
        x_values=tuple(float(c) for c in counts),
        x_label="demos",
    )


def sweep_steps(budget: Budget) -> Table:
    steps = (250, 500, 1000, 2000, 4000)

    def policy_at(x: float, io: str, inpaint: bool) -> Policy:
        policy = _conveyor_policy(budget, budget.demos(CONVEYOR), io, inpaint)
        return replace(policy, steps=min(int(x), policy.steps or int(x)))

    return _conveyor_table(
        "sweep_steps",
        "ConveyorSort success vs training steps (early stopping on the validation loss "
        "still applies)",
        budget,
        steps,
        "steps",
        policy_at,
        rows=WITHOUT_INPAINTING,
    )


def sweep_erase_force(budget: Budget) -> Table:
    forces = (6.0, 8.0, 10.0, 12.0, 14.0)
    n = budget.episodes(20)
    rows = []
    for io in ("E2E", "E2C", "EC2C", "C2C"):
        cells = []
        for force in forces:
            demos = budget.demos(WIPE, erase_force=force)
            cells.append(Cell(Trial(budget.policy(demos, io), episodes=n)))
        rows.append(Row(io, tuple(cells)))
    return Table(
        "sweep_erase_force",
        "Wipe strict success vs the erase threshold (N; demonstrations at each)",
        tuple(f"{f:g} N" for f in forces),
        tuple(rows),
        notes="The default 10 N was chosen just above the gravity sag alone.",
        x_values=forces,
        x_label="erase N",
    )


#: The contact-variation sweep's values (``contact_variation``: 0 none, 1 the default).
VARIATIONS = (0.0, 0.5, 1.0, 2.0)
#: Its tasks and what each cell reads: Wipe strict, the plugs' insertion, the Microwave's Open
#: stage (the button: the contact stage of the paper's E2C failure).
_VARIATION_TASKS = ((WIPE, "success"), (PLUG_CLEAR, "success"), (PLUG_BLIND, "success"),
                    (MICROWAVE, "open"))  # fmt: skip


def _commanding_rows(
    budget: Budget, tasks: tuple[tuple[str, str], ...], keyword: str, values: tuple[float, ...]
) -> tuple[Row, ...]:
    """One row per task and commanding I/O (E2C, EC2C, C2C), one cell per value of the env
    ``keyword`` (demonstrations recorded, a policy trained and 20 held-out episodes at each);
    ``tasks`` pairs each env id with what its cells read."""
    n = budget.episodes(20)
    rows = []
    for env_id, read in tasks:
        task = short_name(env_id)
        at: list[dict[str, Any]] = [{keyword: x} for x in values]
        demos = [budget.demos(env_id, **changed) for changed in at]
        for io in ("E2C", "EC2C", "C2C"):
            cells = tuple(Cell(Trial(budget.policy(d, io), episodes=n), read) for d in demos)
            rows.append(Row(f"{task} {io}", cells, group=task))
    return tuple(rows)


def sweep_contact_variation(budget: Budget) -> Table:
    rows = _commanding_rows(budget, _VARIATION_TASKS, "contact_variation", VARIATIONS)
    return Table(
        "sweep_contact_variation",
        "Success vs the hidden contact variation (contact_variation; demonstrations at each)",
        tuple(f"variation {x:g}" for x in VARIATIONS),
        rows,
        notes=(
            "Demonstrations recorded, policies trained and evaluated at each variation (the "
            "hidden parameters and their ranges: docs/hidden.md); T_obs 1, synchronous chunked "
            "execution at 0.1 s latency, as in the main table; Microwave reads the Open stage "
            "of whole episodes. The backbone is --policy's (the MLP by default: a flow policy "
            "trains 11 minutes a cell, 26 hours for this sweep's 144 cells on this machine)."
        ),
        x_values=VARIATIONS,
        x_label="contact variation",
    )


#: The lead-in sweep's values (``prong_chamfer``, m: v7's flat prongs, then v8's 1 mm about).
CHAMFERS = (0.0, 0.0005, 0.001, 0.0015)


def sweep_prong_chamfer(budget: Budget) -> Table:
    plugs = ((PLUG_CLEAR, "success"), (PLUG_BLIND, "success"))
    return Table(
        "sweep_prong_chamfer",
        "Plug insertion vs the prongs' lead-in (prong_chamfer, mm; demonstrations at each)",
        tuple(f"{x * 1000:g} mm" for x in CHAMFERS),
        _commanding_rows(budget, plugs, "prong_chamfer", CHAMFERS),
        notes=(
            "The default 1 mm was chosen as the smallest of these values at which the "
            "observation-only chunked planner inserted as the privileged one, and a pin's "
            "rounded tip (docs/results.md, 'A lead-in on the prongs'); 0 is v7's flat prongs. "
            "T_obs 1, synchronous chunks at 0.1 s latency, as in the main table."
        ),
        x_values=tuple(x * 1000 for x in CHAMFERS),
        x_label="prong chamfer mm",
    )


SWEEPS = {
    "sweep_erase_force": sweep_erase_force,
    "sweep_belt_speed": sweep_belt_speed,
    "sweep_payload": sweep_payload,
    "sweep_latency": sweep_latency,
    "sweep_gain": sweep_gain,
    "sweep_encoders": sweep_encoders,
    "sweep_operator": sweep_operator,
    "sweep_demos": sweep_demos,
    "sweep_demos_tasks": sweep_demos_tasks,
    "sweep_contact_variation": sweep_contact_variation,
    "sweep_steps": sweep_steps,
    "sweep_prong_chamfer": sweep_prong_chamfer,
}

__all__ = ["SWEEPS"]
