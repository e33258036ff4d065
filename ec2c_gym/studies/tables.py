"""The paper's learned-policy tables as data: which trial fills each cell, beside the paper's.

Each builder takes a :class:`Budget` and returns a :class:`Table`; ``ec2c-gym reproduce``
(:mod:`ec2c_gym.studies.reproduce`) runs its cells. The settings are the paper's where it states
them (T_pred 30, T_exec 15, T_obs 1 and synchronous inference for the quasi-static tasks, T_obs
9 and inpainting for the dynamic ones, observations at 20 Hz); where it does not, they are the
project's documented defaults: the demonstrations per task that the v7 demonstrations sweep
chose (:data:`DEMOS`), a simulated inference latency of 0.1 s, the task state standing in for
vision (or the cameras, ``--obs images``).
Evaluation episodes are the paper's count per cell (20 on the quasi-static tasks and Toss, 50
on ConveyorSort), from seed 1,000,000 on: never a training seed.

What each table is expected to find is data: dated entries in ``expected/<name>.md``
(:mod:`ec2c_gym.studies.expectations`), each written before the run it predicts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from ec2c_gym.envs.registry import CONVEYOR_SORT as CONVEYOR
from ec2c_gym.envs.registry import MICROWAVE, PLUG_BLIND, PLUG_CLEAR, TOSS, WIPE, entry
from ec2c_gym.studies.cells import Demos, Policy, Trial, kwargs

if TYPE_CHECKING:
    from ec2c_gym.policies.recipes import Recipe

#: Demonstrations per task, chosen from ``sweep_demos_tasks`` on v7 (MLP, 50-400): the smallest
#: count past which success stopped rising (Wipe, Microwave: flat from 100), or the count of its
#: best cell where it still rose (ConveyorSort, Toss, PlugBlind: 400; PlugClear: 200, 5/30 against
#: 3/30 at 400).
DEMOS = {PLUG_CLEAR: 200, PLUG_BLIND: 400, CONVEYOR: 400, WIPE: 100, TOSS: 400, MICROWAVE: 100}
#: The cameras of a camera policy (``--obs images``): the paper's wrist camera, and on the
#: Microwave its three streams (the head camera and both wrists).
CAMERAS = {env_id: ("wrist",) for env_id in (PLUG_CLEAR, PLUG_BLIND, CONVEYOR, WIPE, TOSS)} | {
    MICROWAVE: ("head", "left/wrist", "right/wrist")
}
#: The payload of the system-dynamics shift (kg; the paper's 500 g).
PAYLOAD_KG = 0.5
#: First recording seed of the payload demonstrations, so that a union with the nominal ones
#: has no seed twice.
PAYLOAD_SEED = 100_000
#: The latencies of the latency table (s).
LATENCIES_S = (0.1, 0.2, 0.3, 0.4)
#: The backbone name under which every cell trains its task's recipe (:class:`Budget`).
RECIPE = "recipe"


def _same(value: object, default: object) -> bool:
    """Whether ``value`` is ``default``: the same type and equal (an array, or a list for a
    tuple, is kept: the env checks it)."""
    try:
        return type(value) is type(default) and bool(value == default)
    except (TypeError, ValueError):
        return False


def changed_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` less those at ``env_id``'s defaults: the setting a cell really changes
    (a sweep's default column is the tables' cell)."""
    defaults = entry(env_id).keyword_defaults()
    return {k: v for k, v in env_kwargs.items() if k not in defaults or not _same(v, defaults[k])}


@dataclass(frozen=True)
class Budget:
    """How large a study runs: the full settings, or ``quick`` (minutes, for tests).

    ``backbone`` is the policy every cell trains (``mlp``, ``act``, ``diffusion`` or ``flow``),
    or :data:`RECIPE`: each cell its task's recipe (:func:`ec2c_gym.policies.recipes.recipe`),
    its backbone, memory and kept estimate, on demonstrations by its recorder; T_obs and the
    committed prefix stay the row's, for they are what a table compares. ``obs="images"``
    records every task with its cameras (:data:`CAMERAS`) and trains camera policies (no task
    state) instead of task-state ones; ``memory`` frames ``memory_stride`` ticks apart give
    every policy a memory (:mod:`ec2c_gym.envs.memory`), a recipe's included.
    """

    backbone: str = "mlp"
    quick: bool = False
    obs: str = "state"
    memory: int = 0
    memory_stride: int = 15
    memory_of: str = "all"

    def demos(self, env_id: str, seed: int = 0, **env_kwargs: object) -> Demos:
        """The demonstrations of ``env_id``; a keyword at the env's default is left out, so that
        a sweep's default column is the same work as the tables' cell (one cache entry)."""
        n = 3 if self.quick else DEMOS[env_id]
        cameras = CAMERAS[env_id] if self.obs == "images" else ()
        changed = changed_kwargs(env_id, env_kwargs)
        expert = self.backbone == RECIPE and _recipe(env_id, self.obs).expert_demos
        return Demos(env_id, n, seed, kwargs(**changed), cameras=cameras, expert=expert)

    def policy(self, demos: Demos, io: str, obs_history: int = 1, inpaint: bool = False) -> Policy:
        steps = 20 if self.quick else None
        backbone, memory, memory_of, kept = self.backbone, self.memory, self.memory_of, False
        if self.backbone == RECIPE:
            chosen = _recipe(demos.env_id, self.obs)
            backbone, kept = chosen.policy, chosen.kept
            if not memory:
                memory, memory_of = chosen.memory, chosen.memory_of
        return Policy(
            demos,
            io,
            backbone,
            obs_history,
            inpaint,
            0,
            steps,
            self.obs,
            memory,
            self.memory_stride,
            memory_of,
            kept,
        )

    def episodes(self, n: int) -> int:
        return 2 if self.quick else n

    def expected_file(self, table: Table) -> str:
        """The expectations file ``table`` reads under this budget: ``<name>_recipe`` for the
        recipes of task-state policies (camera policies have none), else the table's own."""
        if self.backbone == RECIPE and self.obs == "state":
            return f"{table.name}_{RECIPE}"
        return table.expected_file or table.name


def _recipe(env_id: str, obs: str) -> Recipe:
    # Imported here: the recipes live in the policies package, which needs the lerobot extra.
    from ec2c_gym.policies.recipes import recipe

    return recipe(env_id, obs)


@dataclass(frozen=True)
class Cell:
    """One number: ``read`` of ``trial`` (``success``, a stage, or a summary field such as
    ``jerk``); with ``given``, counted among the episodes that reached that stage (the paper's
    ``33 / 36``)."""

    trial: Trial
    read: str = "success"
    given: str | None = None
    paper: str = ""


@dataclass(frozen=True)
class Row:
    label: str
    cells: tuple[Cell, ...]
    #: The figure's panel of the row (rows of one task side by side); "" for a single panel.
    group: str = ""


@dataclass(frozen=True)
class Table:
    """A table: its rows of cells under ``columns``, and where what was expected of it lives.

    A sweep's columns are the values ``x_values`` of one parameter (``x_label``): its rows are
    also plotted against them. ``expected_file`` is the key of its expectations file
    (:func:`~ec2c_gym.studies.expectations.path`; "" for ``name``).
    """

    name: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[Row, ...]
    notes: str = ""
    x_values: tuple[float, ...] = ()
    x_label: str = ""
    expected_file: str = ""

    def trials(self) -> list[Trial]:
        seen: dict[Trial, None] = {}
        for row in self.rows:
            for cell in row.cells:
                seen.setdefault(cell.trial)
        return list(seen)

    def with_seed(self, seed: int) -> Table:
        """The same table with every policy trained from training seed ``seed``."""

        def reseed(cell: Cell) -> Cell:
            policy = replace(cell.trial.policy, seed=seed)
            return replace(cell, trial=replace(cell.trial, policy=policy))

        rows = tuple(replace(r, cells=tuple(reseed(c) for c in r.cells)) for r in self.rows)
        return replace(self, rows=rows)


IOS = ("E2E", "E2C", "EC2C", "C2C")

# The paper's numbers, as "DP ... / pi0 ..." where it reports both backbones.
_MAIN_PAPER = {
    "E2E": ("0/20 · 0/20", "11/20 · 19/20", "15/20 · 17/20", "14/20 · 13/20", "- · 0/20",
            "- · 0/20", "0/20 · 1/20", "0/20 · 4/20"),
    "E2C": ("14/20 · 18/20", "11/20 · 18/20", "12/20 · 20/20", "12/20 · 18/20", "- · 19/20",
            "- · 8/20", "4/20 · 4/20", "9/20 · 13/20"),
    "EC2C": ("20/20 · 20/20", "12/20 · 19/20", "17/20 · 20/20", "20/20 · 19/20", "- · 19/20",
             "- · 16/20", "13/20 · 18/20", "17/20 · 20/20"),
}  # fmt: skip


def main_results(budget: Budget) -> Table:
    """[tab:main_results] Microwave stage-wise, PlugClear, PlugBlind, Wipe strict/effective."""
    n = budget.episodes(20)
    microwave, clear, blind, wipe = (
        budget.demos(e) for e in (MICROWAVE, PLUG_CLEAR, PLUG_BLIND, WIPE)
    )
    rows = []
    for io in IOS:
        paper = _MAIN_PAPER.get(io, ("",) * 8)
        mw = budget.policy(microwave, io)
        cells = [
            Cell(Trial(mw, episodes=n, start_stage=stage), stage)
            for stage in ("open", "grasp", "place", "close")
        ]
        cells += [
            Cell(Trial(budget.policy(clear, io), episodes=n)),
            Cell(Trial(budget.policy(blind, io), episodes=n)),
        ]
        wipe_trial = Trial(budget.policy(wipe, io), episodes=n)
        cells += [Cell(wipe_trial, "strict"), Cell(wipe_trial, "effective")]
        rows.append(Row(io, tuple(replace(c, paper=p) for c, p in zip(cells, paper, strict=True))))
    return Table(
        "main_results",
        "Manipulation capability (paper: DP · pi0)",
        ("Microwave Open", "Grasp", "Place", "Close", "Plug (Clear)", "Plug (Blind)",
         "Wipe strict", "Wipe effective"),
        tuple(rows),
        notes=(
            "Each Microwave stage is scored from where the scripted operator begins it "
            "(start_stage), as the paper scores the stages independently. The PlugBlind "
            "demonstrations come from PlugBlindOperator: it aims at the policy's estimate, "
            "feels the jam on the faceplate in the mismatch and re-aims from where the holes "
            "show. EC2C normalises E and C by their pooled statistics; the I/Os that read one "
            "column keep its own (docs/policies.md)."
        ),
    )  # fmt: skip


def _dynamic_rows(budget: Budget) -> list[tuple[str, Policy | None, str, Policy | None, str]]:
    """(label, ConveyorSort policy, mode, Toss policy, mode) for the dynamic-task rows."""
    conveyor, toss = budget.demos(CONVEYOR), budget.demos(TOSS)

    def pair(io: str, inpaint: bool = False) -> tuple[Policy, Policy]:
        return (
            budget.policy(conveyor, io, 9, inpaint),
            budget.policy(toss, io, 9, inpaint),
        )

    rows: list[tuple[str, Policy | None, str, Policy | None, str]] = []
    for label, io, inpaint, mode in (
        ("E2E naive async", "E2E", False, "naive_async"),
        ("E2C naive async", "E2C", False, "naive_async"),
        ("EC2C naive async", "EC2C", False, "naive_async"),
        ("EC2C sync", "EC2C", True, "sync"),
        ("EC2C inpainting", "EC2C", True, "inpaint"),
        ("C2C naive async", "C2C", False, "naive_async"),
    ):
        c, t = pair(io, inpaint)
        rows.append((label, c, mode, t, mode))
    return rows


_DYNAMIC_PAPER = {
    "E2E naive async": ("DP 36/50 · pi0 35/50", "33/36 · 32/35", "17/33 · 16/32", "- · 17/20"),
    "E2C naive async": ("DP 44/50 · pi0 46/50", "36/44 · 45/46", "20/36 · 28/45", "- · 17/20"),
    "EC2C naive async": ("DP 46/50", "46/46", "41/46", "-"),
    "EC2C sync": ("pi0 0/50", "-", "-", "pi0 14/20"),
    "EC2C inpainting": ("pi0 50/50", "49/50", "48/49", "pi0 18/20"),
}


def dynamic_tasks(budget: Budget) -> Table:
    """[tab:dynamic_tasks] ConveyorSort (Grasp, Place | Grasp, Sort | Place) and Toss."""
    n_conveyor, n_toss = budget.episodes(50), budget.episodes(20)
    rows = []
    for label, conveyor, mode, toss, toss_mode in _dynamic_rows(budget):
        paper = _DYNAMIC_PAPER.get(label, ("",) * 4)
        c = Trial(conveyor, mode=mode, episodes=n_conveyor)  # type: ignore[arg-type]
        cells = (
            Cell(c, "grasped", paper=paper[0]),
            Cell(c, "placed", given="grasped", paper=paper[1]),
            Cell(c, "sorted", given="placed", paper=paper[2]),
            Cell(Trial(toss, mode=toss_mode, episodes=n_toss), paper=paper[3]),  # type: ignore[arg-type]
        )
        rows.append(Row(label, cells))
    return Table(
        "dynamic_tasks",
        "Dynamic manipulation, T_obs 9 (Place and Sort counted among the episodes that "
        "grasped / placed, as the paper does)",
        ("Conveyor Grasp", "Place", "Sort", "Toss"),
        tuple(rows),
        notes=(
            "The EC2C sync and inpainting rows are one checkpoint trained with committed "
            "prefixes (inpainting); the naive-async rows are trained without."
        ),
        # The flow backbone's run was expected apart (a stronger learner, not another table).
        expected_file="dynamic_tasks_flow" if budget.backbone == "flow" else "",
    )


def horizon_ablation(budget: Budget) -> Table:
    """[tab:horizon_ablation] EC2C with T_obs 1 vs 9 on PlugClear, PlugBlind, ConveyorSort."""
    rows = []
    for label, env_id, n, inpaint, mode, paper in (
        ("Plug (Clear)", PLUG_CLEAR, 20, False, "sync", ("19/20", "12/20")),
        ("Plug (Blind)", PLUG_BLIND, 20, False, "sync", ("16/20", "12/20")),
        ("Weight Sorting", CONVEYOR, 50, True, "inpaint", ("18/30", "48/49")),
    ):
        demos = budget.demos(env_id)
        cells = tuple(
            Cell(
                Trial(budget.policy(demos, "EC2C", t, inpaint), mode, episodes=budget.episodes(n)),
                paper=p,
            )
            for t, p in zip((1, 9), paper, strict=True)
        )
        rows.append(Row(label, cells))
    return Table(
        "horizon_ablation",
        "Observation horizon, EC2C (paper: pi0)",
        ("T_obs = 1", "T_obs = 9"),
        tuple(rows),
    )


def latency_results(budget: Budget) -> Table:
    """[tab:latency_results] naive async vs inpainting on ConveyorSort at 0.1-0.4 s."""
    demos = budget.demos(CONVEYOR)
    inpainting = budget.policy(demos, "EC2C", 9, inpaint=True)
    n = budget.episodes(50)
    paper = {  # (success, jerk) per latency
        "naive_async": (("50/50", "0.75"), ("47/50", "0.80"), ("45/50", "1.01"), ("40/50", "1.28")),
        "inpaint": (("50/50", "0.75"), ("48/50", "0.78"), ("48/50", "0.82"), ("45/50", "0.88")),
    }
    rows = []
    for label, mode in (("Naive async", "naive_async"), ("Inpainting (ours)", "inpaint")):
        cells: list[Cell] = []
        for latency, (success, jerk) in zip(LATENCIES_S, paper[mode], strict=True):
            trial = Trial(inpainting, mode, latency, n)
            cells += [
                Cell(trial, paper=success),
                Cell(trial, "jerk", paper=jerk),
                Cell(trial, "switch_jump_mm"),
                Cell(trial, "first_switch_jump_mm"),
            ]
        rows.append(Row(label, tuple(cells)))
    what = ("succ", "jerk", "jump", "1st jump")
    columns = tuple(f"{round(1000 * s)} ms {w}" for s in LATENCIES_S for w in what)
    return Table(
        "latency_results",
        "Inference latency on ConveyorSort, EC2C T_obs 9, one checkpoint trained with "
        "inpainting (jerk in m/s^3 of the executed TCP; jump: commanded TCP jump at chunk "
        "switches, mm; paper: pi0, its jerk in its own units)",
        columns,
        tuple(rows),
    )


def payload_generalization(budget: Budget) -> Table:
    """[tab:payload_generalization] Microwave, nominal (A) vs 0.5 kg payload (B), E2C and EC2C;
    with camera policies (``budget.obs == "images"``) the paper's visual scenes 1 and 2 too."""
    if budget.obs == "images":
        return _visual_generalization(budget)
    a = budget.demos(MICROWAVE)
    b = budget.demos(MICROWAVE, payload_mass=PAYLOAD_KG, seed=PAYLOAD_SEED)
    both = Demos(MICROWAVE, parts=(a, b))
    on_a, on_b = kwargs(payload_mass=0.0), kwargs(payload_mass=PAYLOAD_KG)
    cells = ((a, on_a, 20), (a, on_b, 10), (b, on_b, 10), (both, on_a, 10), (both, on_b, 10))
    return Table(
        "payload_generalization",
        "System-dynamics shift on Microwave: A nominal, B a 0.5 kg payload on the wrist "
        "(paper: pi0; its visual variants 1/2 need camera policies: --obs images)",
        ("A -> A", "A -> B", "B -> B", "A+B -> A", "A+B -> B"),
        _generalization_rows(budget, cells, PAYLOAD_PAPER),
        notes=(
            "The paper's subscripts are two visual scenes; the policies here see the task "
            "state, not images, so a visual shift leaves their inputs unchanged and its cells "
            "(A1 B2 -> A2, A1 A2 B2 -> A2) reduce to A+B -> A. The payload is on every arm's "
            "wrist (payload_mass)."
        ),
    )  # fmt: skip


#: The paper's Table 5 (pi0), per I/O, in the order of the columns.
PAYLOAD_PAPER = {
    "E2C": ("18/20", "0/10", "7/10", "0/10", "10/10"),
    "EC2C": ("20/20", "8/10", "8/10", "10/10", "10/10"),
}
#: First recording seed of the second visual scene's nominal demonstrations.
VISUAL_SEED = 200_000


def _generalization_rows(budget: Budget, cells: tuple, paper: dict) -> tuple[Row, ...]:
    rows = []
    for io in ("E2C", "EC2C", "C2C"):
        row = [
            Cell(Trial(budget.policy(demos, io), episodes=budget.episodes(n), env_kwargs=shift))
            for demos, shift, n in cells
        ]
        marks = paper.get(io, ("",) * len(cells))
        rows.append(Row(io, tuple(replace(c, paper=p) for c, p in zip(row, marks, strict=True))))
    return tuple(rows)


def _visual_generalization(budget: Budget) -> Table:
    """Table 5 with its real cells: dynamics A / B (no payload / 0.5 kg), scenes 1 / 2
    (``visual_condition`` A1 / A2), camera policies."""
    a1 = budget.demos(MICROWAVE)
    a2 = budget.demos(MICROWAVE, visual_condition="A2", seed=VISUAL_SEED)
    b2 = budget.demos(MICROWAVE, payload_mass=PAYLOAD_KG, visual_condition="A2", seed=PAYLOAD_SEED)
    on_a1 = kwargs(payload_mass=0.0, visual_condition="A1")
    on_a2 = kwargs(payload_mass=0.0, visual_condition="A2")
    on_b2 = kwargs(payload_mass=PAYLOAD_KG, visual_condition="A2")
    a1b2 = Demos(MICROWAVE, parts=(a1, b2))
    a1a2b2 = Demos(MICROWAVE, parts=(a1, a2, b2))
    cells = (
        (a1, on_a1, 20), (a1, on_b2, 10), (b2, on_b2, 10), (a1b2, on_a2, 10), (a1a2b2, on_a2, 10),
    )  # fmt: skip
    return Table(
        "payload_generalization",
        "System-dynamics and visual shift on Microwave, camera policies: A nominal, B a 0.5 kg "
        "payload on the wrist; 1 and 2 two visual scenes (visual_condition A1, A2) (paper: pi0)",
        ("A1 -> A1", "A1 -> B2", "B2 -> B2", "A1 B2 -> A2", "A1 A2 B2 -> A2"),
        _generalization_rows(budget, cells, PAYLOAD_PAPER),
        expected_file="payload_generalization_images",
        notes=(
            "Scene 2 is visual_condition A2 (docs/envs.md): another key light and headlight, "
            "another tabletop, the cameras remounted each episode. The payload is on every "
            "arm's wrist (payload_mass). The cameras are the head camera and both wrists."
        ),
    )


TABLES = {
    "main_results": main_results,
    "dynamic_tasks": dynamic_tasks,
    "horizon_ablation": horizon_ablation,
    "payload_generalization": payload_generalization,
    "latency_results": latency_results,
}

__all__ = ["RECIPE", "TABLES", "Budget", "Cell", "Row", "Table"]
