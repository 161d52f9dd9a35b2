"""The paper's stage-2 experiments as commands: ``fisher reproduce fig8|fig9|table2|table3|datasets``.

- fig8: MAIGDT vs CQL in scenario 1 for N = 2, 3, 4, each trained on the
  "expert" (MADAC) and on the "sub-optimal" (SAC+CTDE) dataset of scenario 1;
  normalised-reward curves against gradient steps, mean +- std over 3 seeds.
- fig9: one MAIGDT per N (2, 4) and training seed, trained on the expert datasets of ``2-cw``
  and ``2-ccw``, evaluated on each task conditioned on that task's
  demonstration; E(min-distance) against the demonstration's and the side of
  the obstacle the team goes round.
- table2: scenario 4, the six metrics of APF and MPC (N = 2, 3, 4), SAC+CTDE
  in the three reward settings (N = 2) and FISHER (N = 2, 3, 4; MAIGDT on the
  expert datasets of scenarios 1-5, conditioned on a scenario-4
  demonstration), each learner over 3 training seeds; repeated with the
  target from the EKF and with twice the default current (robustness beyond
  the paper).
- table3: the table2 FISHER models in G1 and G2 (N = 2, 3, 4), 10 randomised
  evaluations each, conditioned on the demonstration of scenarios 1-5 that
  :mod:`fisher.learn.demo_choice` picks for each new layout.
- datasets: the "expert" and "sub-optimal" datasets of scenarios 1-5 for
  N = 2, 3, 4 (their source runs and episodes, no learner); run in the folder
  of the other experiments it makes theirs too.

An experiment is four phases of independent tasks, run on a backend of
:mod:`fisher.experiments.backends`; each task's output is a file, so an
interrupted experiment continues where it stopped, and experiments sharing an
``OUT`` folder share their runs (table3 reuses table2's FISHER models):

1. source runs (``OUT/runs/``, ordinary ``fisher train`` folders): MADAC on the
   APF demonstrations (the expert datasets' policy), SAC+CTDE on the cooperative
   reward (the sub-optimal datasets' policy), table2's SAC+CTDE baselines, all
   through :func:`fisher.experiments.reproduce.run_one`; with ``shipped_sources``,
   a dataset's source is the shipped policy of its algorithm, scenario and N
   where one ships (``fisher/learn/pretrained``) and is not trained;
2. datasets (``OUT/datasets/KIND_sS_nN.npz``, the ``fisher collect`` format):
   episodes of a source policy with deterministic actions (the actor's mean)
   on randomised layouts, seeds from 300000;
3. offline runs (``OUT/runs/``, ``fisher train maigdt|cql`` folders);
4. evaluations (``OUT/evals/NAME.json`` and the first episode's record): the
   six metrics per episode on randomised layouts, seeds from 400000.

With ``dagger`` = K (table2, table3; not in the paper) phase 3 is followed by K DAgger
iterations (:mod:`fisher.experts.dagger`): in iteration k each FISHER model of iteration
k - 1 drives 20 randomised scenario-4 layouts (seeds 310000 + 10000 (k - 1) .. + 19), every
visited state labelled with the same model's action through the CBF safety filter
(``OUT/datasets/daggerK_RUN.npz``, with the demonstration the driver was conditioned on), and a
model is trained afresh on its data and all the relabelled episodes so far
(``OUT/runs/RUN_daggerK``).  With ``dagger_steps`` = S the model of iteration k - 1 is instead
fine-tuned for S steps on them (``OUT/runs/RUN_daggerKftS``; relabelled files of iterations
k >= 2 ``daggerKftS_RUN.npz``).  With ``dagger_correction_weight`` = W > 1 every training window
whose label the filter changed is drawn W times as often as the others (``...cwW`` in the
names of the runs and of the relabelled files of k >= 2).  The last iteration's models are
evaluated as the rows "FISHER + DAgger (K = k)" (", fine-tuned S steps" with S, ", corrections
x W" with W).  ``dagger_label_separation_m`` and ``dagger_labeller`` set the labelling filter's
AUV spacing and whose action it filters (``sepD``, ``apffb`` in the names).  With
``dagger_scenarios`` the iterations' episodes are spread over those training scenarios' layouts,
one file each (``..._RUN_sS.npz``, ``on1+2+...`` in the names), each conditioned on its
scenario's first APF demonstration.

Outputs: ``OUT/NAME.csv``, ``OUT/NAME.md`` (the table, laid out like the
paper's), ``OUT/NAME.png`` (fig8's curves; the tables' and fig9's
trajectories; the datasets' E(min-distance) per scenario).  ``--quick`` shrinks every budget (tiny networks, one or two
episodes per stage, APF as the only expert) to exercise every path.
"""
from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from fisher.experiments.backends import check_backend, map_runs, worker_pool
from fisher.experiments.folder import stamp_folder
from fisher.experiments.dagger_chain import LABEL_SEPARATION_M, DaggerChain
from fisher.experiments.names import (DAGGER_EPISODES, DAGGER_EPISODES_QUICK, MAX_DAGGER, QUICK_TRAIN_SCENARIOS, STAGE2,
                                      TRAIN_SCENARIOS)
from fisher.experiments.reproduce import (RunSpec, _demos, _reference, check_bc_weight, folder_settings, full_demos,
                                          run_one)
from fisher.experts.safety import SafetyFilterConfig

DATASET_SOURCES = {"expert": "madac", "sub-optimal": "sac-ctde"}
# The learners of each experiment's rows (``--algorithms`` picks a subset; FISHER's stage 2 is maigdt).
LEARNERS = {"fig8": ("maigdt", "cql"), "fig9": ("maigdt",), "table2": ("sac-ctde", "maigdt"), "table3": ("maigdt",),
            "datasets": tuple(DATASET_SOURCES.values())}  # datasets: the source algorithms of its kinds
CONDITIONS = ("nominal", "ekf", "current-2x")  # table2: nominal, EKF target, twice the default current
# APF and MPC read the true world state, so the EKF changes nothing of theirs: their EKF row is the nominal one.
EXPERT_CONDITIONS = ("nominal", "current-2x")
DATASET_SEED, EVAL_SEED = 300_000, 400_000
# DAgger's layouts: iteration k records seeds DAGGER_SEED + DAGGER_SEED_STRIDE (k - 1) on, apart from the
# datasets' and the evaluations' seeds for up to MAX_DAGGER iterations.
DAGGER_SEED, DAGGER_SEED_STRIDE = 310_000, 10_000
OFFLINE_STEPS = 20_000  # gradient steps of an offline run (the paper gives none; --steps changes it)
SAC_SETTINGS = ("cooperative", "mixed", "split")


def condition_overrides(condition: str) -> dict:
    """EnvConfig overrides of an evaluation condition (every one on randomised layouts)."""
    from fisher.dynamics.current import CurrentParams
    if condition == "nominal":
        return {"randomize": True}
    if condition == "ekf":
        return {"randomize": True, "target_source": "ekf"}
    if condition == "current-2x":
        c = CurrentParams()
        return {"randomize": True, "current": dataclasses.replace(c, mean_speed_mps=2 * c.mean_speed_mps,
                                                                   sigma_mps=2 * c.sigma_mps)}
    raise ValueError(f"condition must be one of {CONDITIONS}, got {condition!r}")


# --------------------------------------------------------------------------------------------------
# What an experiment is made of.


@dataclass(frozen=True)
class DataSpec:
    """An offline dataset: episodes of the ``kind``'s source policy in ``scenario`` with N AUVs."""

    kind: str
    scenario: str
    n_agents: int

    @property
    def name(self) -> str:
        return f"{self.kind}_s{self.scenario}_n{self.n_agents}"


@dataclass(frozen=True)
class OfflineSpec:
    """An offline run: ``algorithm`` on ``data``, evaluated during training on ``scenario``."""

    algorithm: str
    data: tuple[DataSpec, ...]
    scenario: str
    n_agents: int
    seed: int
    history_weight: float = 0.0  # maigdt: MAIGDTConfig.history_weight (not in the paper)
    action_tokens: bool = True  # maigdt: MAIGDTConfig.action_tokens (False: not in the paper)
    dagger: int = 0  # maigdt: the DAgger iterations behind this run (not in the paper; 0: none)
    chain: DaggerChain = DaggerChain()  # the settings its iterations share (dagger >= 1)

    def __post_init__(self):
        if self.chain.scenarios == (self.scenario,):
            raise ValueError(f"OfflineSpec: chain.scenarios {self.chain.scenarios} are the run's own scenario "
                             "alone: give () (DaggerChain.from_options does)")
        if (given := self.chain.settings()) and not self.dagger:
            raise ValueError(f"OfflineSpec: chain {given} holds settings of DAgger iterations; the run without "
                             "DAgger (dagger 0) has none")

    @property
    def name(self) -> str:
        kinds = sorted({d.kind for d in self.data})
        scen = "+".join(d.scenario for d in self.data if d.kind == kinds[0])
        hw = f"_hw{self.history_weight:g}" if self.history_weight else ""
        na = "" if self.action_tokens else "_noact"
        dg = f"_dagger{self.dagger}{self.chain.tag()}" if self.dagger else ""
        return (f"{self.algorithm}_{'+'.join(kinds)}_s{scen}_on{self.scenario}_n{self.n_agents}_seed{self.seed}"
                f"{hw}{na}{dg}")

    @property
    def dagger_layouts(self) -> tuple[str, ...]:
        """The scenarios of the DAgger iterations' layouts."""
        return self.chain.layouts(self.scenario)

    @property
    def dagger_units(self) -> tuple[tuple[str, str | None], ...]:
        """Each iteration's files as (layouts' scenario, demonstration's scenario or None):
        :meth:`DaggerChain.units`."""
        return self.chain.units(self.scenario)

    @property
    def driver(self) -> "OfflineSpec":
        """The run of the previous DAgger iteration (its model drove this iteration's episodes)."""
        if self.dagger < 1:
            raise ValueError(f"{self.name} is no DAgger iteration (dagger = {self.dagger})")
        first = self.dagger == 1  # its driver is the model without DAgger, shared by every chain
        if first:
            return self._base()
        return dataclasses.replace(self, dagger=self.dagger - 1)

    def _base(self) -> "OfflineSpec":
        return dataclasses.replace(self, dagger=0, chain=DaggerChain())

    def dagger_datasets(self) -> list[str]:
        """The file names (in OUT/datasets) of the relabelled episodes this run trains on besides
        ``data``: iteration j's (j = 1..dagger; one file per scenario of ``chain.scenarios``, if
        given), driven by the run of iteration j - 1 (the first iteration's driver, the model without
        DAgger, is shared by every chain; its files depend on the labels' settings alone)."""
        return [f for j in range(1, self.dagger + 1) for f in self.iteration_datasets(j)]

    def iteration_datasets(self, j: int) -> list[str]:
        """The file names of iteration j's relabelled episodes, in the order of ``dagger_units``."""
        stem = f"dagger{j}{self.chain.tag() if j > 1 else self.chain.labels_tag()}_{self._base().name}"
        if not self.chain.scenarios and not self.chain.demos:
            return [f"{stem}.npz"]
        return [stem + (f"_s{layout}" if self.chain.scenarios else "") + (f"_d{demo}" if demo else "") + ".npz"
                for layout, demo in self.dagger_units]


@dataclass(frozen=True)
class EvalSpec:
    """Episodes of one controller: ``policy`` is "apf", "mpc", "run:NAME" (an online run) or
    "offline:NAME" (an offline run); ``demo`` (MAIGDT): None (the demonstration its file
    carries), a scenario (the first APF demonstration of it) or "choice" (the rule of
    :mod:`fisher.learn.demo_choice` over the APF demonstrations of scenarios 1-5)."""

    label: str
    policy: str
    scenario: str
    n_agents: int
    condition: str = "nominal"
    seed: int | None = None  # the learner's training seed (None: an expert)
    demo: str | None = None
    episodes: int = 5
    safety_filter: bool = False  # the policy's actions through fisher.experts.safety's CBF filter

    @property
    def name(self) -> str:
        who = self.policy.split(":")[-1]
        demo = f"_demo-{self.demo}" if self.demo else ""
        cbf = "_cbf" if self.safety_filter else ""
        return f"{who}_s{self.scenario}_n{self.n_agents}_{self.condition}{demo}{cbf}_{self.episodes}ep"


@dataclass(frozen=True)
class Plan:
    experiment: str
    quick: bool
    sources: tuple[RunSpec, ...]
    datasets: tuple[DataSpec, ...]
    offline: tuple[OfflineSpec, ...]
    evals: tuple[EvalSpec, ...]
    bc_weight: float = 0.0  # the MADAC source runs' BC term
    steps: int = OFFLINE_STEPS  # gradient steps of every offline run
    # MAIGDT's history term; in the run names, not the folder's stamp, so that runs with and without
    # it share a folder's source runs and datasets.
    history_weight: float = 0.0
    action_tokens: bool = True  # MAIGDT's, named like history_weight
    dagger: int = 0  # DAgger iterations of the FISHER models (table2, table3), named like history_weight
    chain: DaggerChain = DaggerChain()  # the settings those iterations share
    # The datasets' sources from the shipped policies where (algorithm, scenario, N) ships one (not trained)...
    shipped_sources: bool = False
    # ... except these datasets (names), whose source run the folder already holds (:func:`in_folder`).
    own_sources: tuple[str, ...] = ()
    # The datasets (names) whose source shipped when the plan was made: a file shipped while the
    # experiment runs does not change the source of a dataset whose run it planned.
    shipped_names: tuple[str, ...] = ()

    def folder_settings(self) -> dict:
        """The experiment folder's stamp (:mod:`fisher.experiments.folder`)."""
        steps = None if self.steps == offline_steps(self.quick) else self.steps  # the default is not stamped
        settings = folder_settings(self.quick, source_episodes(self.quick), bc_weight=self.bc_weight,
                                   offline_steps=steps)
        if self.shipped_sources:  # stamped only when set, so that folders made before it stay valid
            settings["shipped_sources"] = True
        return settings

    def shipped(self, d: DataSpec) -> Path | None:
        """The shipped policy file that is ``d``'s source, or None where a source run makes it."""
        if d.name in self.own_sources or d.name not in self.shipped_names:
            return None
        return shipped_source(d, self.shipped_sources)

    def source_task(self, out: Path, d: DataSpec) -> str:
        """What :func:`collect_one` loads ``d``'s source from: ``shipped:FILE`` (resolved where the
        task runs, so a Ray node reads its own installed copy) or the source run's folder in OUT/runs."""
        shipped = self.shipped(d)
        return f"shipped:{shipped.name}" if shipped else str(out / "runs" / _source(d, self.quick, self.bc_weight).name)

    def expert_label(self, d: DataSpec) -> str:
        """The ``expert`` recorded in ``d``'s dataset: ``ALGO:RUN`` for a source run, or
        ``ALGO:shipped:FILE@DIGEST`` for a shipped policy (another file's content is another source)."""
        shipped = self.shipped(d)
        if shipped is not None:
            from fisher.learn.runfiles import file_digest
            return f"{DATASET_SOURCES[d.kind]}:shipped:{shipped.name}@{file_digest(shipped)[:12]}"
        source = _source(d, self.quick, self.bc_weight)
        return f"{source.algorithm}:{source.name}"


def offline_steps(quick: bool, steps: int | None = None) -> int:
    """Gradient steps of every offline run: ``steps``, or 40 (quick) or 20000."""
    return steps or (40 if quick else OFFLINE_STEPS)


def dataset_episodes(quick: bool) -> int:
    """Episodes of every dataset (quick: 1)."""
    return 1 if quick else 20


def finished_dataset(out: Path, d: DataSpec, p: Plan):
    """``d``'s dataset in OUT/datasets where it holds all its episodes from its source, else None
    (a recording in progress or cut short: :func:`collect_one` rewrites the file after every episode)."""
    from fisher.data.dataset import complete_dataset
    return complete_dataset(out / "datasets" / f"{d.name}.npz", **_dataset_identity(
        d, dataset_episodes(p.quick), p.expert_label(d)))


def _dataset_identity(d: DataSpec, episodes: int, expert: str) -> dict:
    """What a complete dataset of ``d`` holds (:func:`fisher.data.dataset.holds_episodes`'s arguments)."""
    return dict(episodes=episodes, seeds=range(DATASET_SEED, DATASET_SEED + episodes), scenario=d.scenario,
                n_agents=d.n_agents, expert=expert)


def source_episodes(quick: bool) -> int:
    """Training episodes of a stage-1 source run (the paper's 120; quick: 1)."""
    return 1 if quick else 120


def _source(d: DataSpec, quick: bool, bc_weight: float = 0.0) -> RunSpec:
    algorithm = DATASET_SOURCES[d.kind]
    return RunSpec("stage2", algorithm, d.scenario, d.n_agents, 0, full_demos(quick), quick,
                   source_episodes(quick), bc_weight=bc_weight if algorithm == "madac" else 0.0)


def in_folder(p: Plan, out: Path) -> Plan:
    """``p`` in folder ``out``: a dataset whose source run the folder already holds keeps that run as
    its source, even where a policy for it has been shipped since (the folder's data stay the same)."""
    if not p.shipped_sources:
        return p
    from fisher.learn.train import CHECKPOINT_FILE
    own = tuple(d.name for d in p.datasets if d.name in p.shipped_names
                and (out / "runs" / _source(d, p.quick, p.bc_weight).name / CHECKPOINT_FILE).is_file())
    if not own:
        return p
    runs = [_source(d, p.quick, p.bc_weight) for d in p.datasets if d.name in own]
    return dataclasses.replace(p, own_sources=own, sources=tuple({r.name: r for r in list(p.sources) + runs}.values()))


def check_dataset_sources(p: Plan, out: Path) -> None:
    """ValueError, before any work, if a dataset file in OUT/datasets was recorded from another
    source than ``p`` gives it (a shipped policy that changed or was shipped after the folder recorded
    it): it would be recorded again under runs trained on the old one."""
    from fisher.data.dataset import dataset_expert
    wrong = []
    for d in p.datasets:
        had = dataset_expert(out / "datasets" / f"{d.name}.npz")
        if had is not None and had != p.expert_label(d):
            wrong.append(f"{d.name}: recorded from {had!r}, now {p.expert_label(d)!r}")
    if wrong:
        raise ValueError(f"--out {str(out)!r} holds datasets of other sources ({'; '.join(wrong[:4])}"
                         f"{'; ...' if len(wrong) > 4 else ''}); give the experiment another folder")


def shipped_source(d: DataSpec, shipped_sources: bool) -> Path | None:
    """With ``shipped_sources``, the shipped policy of ``d``'s source algorithm (MADAC for an expert
    dataset, SAC+CTDE for a sub-optimal one), scenario and N
    (:func:`fisher.learn.pretrained.pretrained_path`) where one ships; else None (a source run trains it)."""
    if not shipped_sources:
        return None
    from fisher.learn.pretrained import pretrained_path
    path = pretrained_path(DATASET_SOURCES[d.kind], d.scenario, d.n_agents)
    return path if path.is_file() else None


def _grid(experiment: str, quick: bool, agents, seeds):
    full_n = (2, 4) if experiment == "fig9" else (2, 3, 4)
    grid_n, grid_s = ((2,), (0,)) if quick else (full_n, (0, 1, 2))
    for name, chosen, grid in (("agents", agents, grid_n), ("seeds", seeds, grid_s)):
        if chosen is not None and not set(chosen) <= set(grid):
            raise ValueError(f"{name} must be a subset of {list(grid)} for {experiment}"
                             f"{' --quick' if quick else ''}, got {sorted(chosen)}")
    return ([n for n in grid_n if agents is None or n in agents], [s for s in grid_s if seeds is None or s in seeds])


def _fisher(n: int, seed: int, quick: bool, history_weight: float = 0.0, action_tokens: bool = True,
            dagger: int = 0, chain: DaggerChain = DaggerChain()) -> list[OfflineSpec]:
    """FISHER's stage 2 for tables II and III: MAIGDT on the expert datasets of scenarios 1-5, then
    each of ``dagger`` DAgger iterations' runs of ``chain`` (the last is the one evaluated)."""
    o = OfflineSpec("maigdt", tuple(DataSpec("expert", s, n) for s in _train_scenarios(quick)), "4", n, seed,
                    history_weight, action_tokens)
    return [o] + [dataclasses.replace(o, dagger=k, chain=chain) for k in range(1, dagger + 1)]


def run_steps(o: OfflineSpec, steps: int) -> int:
    """Gradient steps of offline run ``o`` in a plan of ``steps``: a fine-tuned DAgger iteration's own."""
    return o.chain.steps if o.dagger and o.chain.steps else steps


def init_file(o: OfflineSpec, out: Path) -> Path | None:
    """The policy file offline run ``o`` starts from (a fine-tuned DAgger iteration's driver), or None."""
    if not (o.dagger and o.chain.steps):
        return None
    from fisher.learn.policy import POLICY_FILE
    return Path(out) / "runs" / o.driver.name / POLICY_FILE


def check_dagger(dagger, experiment: str) -> int:
    """The DAgger iterations as an int, or a ValueError naming the parameter and its range."""
    if isinstance(dagger, bool) or not isinstance(dagger, int) or not 0 <= dagger <= MAX_DAGGER:
        raise ValueError(f"dagger must be an integer in [0, {MAX_DAGGER}], got {dagger!r}")
    if dagger and experiment not in ("table2", "table3"):
        raise ValueError(f"dagger: an option of table2 and table3 (their FISHER models), got {dagger} for "
                         f"{experiment}")
    return dagger


def dagger_episodes(quick: bool) -> int:
    """Relabelled episodes per model per DAgger iteration."""
    return DAGGER_EPISODES_QUICK if quick else DAGGER_EPISODES


def check_history_weight(history_weight) -> float:
    """MAIGDT's history weight as a float, or a ValueError naming the parameter and its range."""
    if isinstance(history_weight, bool) or not isinstance(history_weight, (int, float)) or \
            not 0.0 <= history_weight < 1e6:
        raise ValueError(f"history_weight must be a number in [0, 1e6), got {history_weight!r}")
    return float(history_weight)


def _train_scenarios(quick: bool) -> tuple[str, ...]:
    """The scenarios of stage 2's data (quick: two of them)."""
    return QUICK_TRAIN_SCENARIOS if quick else TRAIN_SCENARIOS


def plan(experiment: str, quick: bool = False, agents=None, seeds=None, bc_weight: float = 0.0,
         algorithms=None, steps: int | None = None, history_weight: float = 0.0, action_tokens: bool = True,
         shipped_sources: bool = False, safety_filter: bool = False, dagger: int = 0, dagger_steps: int = 0,
         dagger_correction_weight: float = 1.0, dagger_label_separation_m: float = LABEL_SEPARATION_M,
         dagger_labeller: str = "self", dagger_scenarios=(), dagger_demos=()) -> Plan:
    """The tasks of ``experiment``; ``agents``/``seeds`` restrict its grid of N and training seeds,
    ``algorithms`` its learners (a subset of ``LEARNERS[experiment]``; the experts' rows stay);
    ``bc_weight``: the BC term of the MADAC source runs (not in the paper; 0: the paper's MADAC);
    ``steps``: gradient steps of the offline runs (default 20000; quick: 40); ``history_weight``:
    MAIGDT's history term (not in the paper; 0: the paper's loss); ``action_tokens``: MAIGDT's past
    actions in its history (True: the paper's); ``shipped_sources``: each dataset's source policy
    from the shipped file of its algorithm, scenario and N where one ships (``fisher/learn/pretrained``),
    so that stage 2 needs no stage-1 training there; the other sources train as usual;
    ``safety_filter`` (table2, table3; not in the paper): each FISHER evaluation again with its actions
    through the CBF safety filter (:mod:`fisher.experts.safety`), labelled "FISHER + CBF filter";
    ``dagger`` (table2, table3; not in the paper): that many DAgger iterations of each FISHER model,
    the last evaluated as "FISHER + DAgger (K = dagger)" beside "FISHER"; ``dagger_steps`` (not in the
    paper; 0: each iteration's model trained afresh for ``steps``): each iteration's model starts from
    the previous one's and is fine-tuned for that many steps (rows "FISHER + DAgger (K = k, fine-tuned S
    steps)"); ``dagger_correction_weight`` W (not in the paper; 1: uniform): the iterations' training
    windows whose label the filter changed drawn W times as often as the others;
    ``dagger_label_separation_m`` (not in the paper; default the CBF filter's 3 m): the distance the
    labelling filter keeps between the AUVs' look-ahead points (rows "..., labels keep D m apart");
    ``dagger_labeller`` (not in the paper; "self": the driving model's own action): whose action the filter
    labels with, "apf-feedback" for the APF's field on the visited state (rows "..., labelled by
    apf-feedback"); ``dagger_scenarios`` (not in the paper; empty: scenario 4's layouts alone): the
    training scenarios whose layouts the iterations' episodes are spread over, each conditioned on
    its scenario's first APF demonstration (rows "..., on layouts of scenarios 1+2+3+4+5");
    ``dagger_demos`` (not in the paper; empty: each layout's own): the training scenarios whose first APF
    demonstration conditions the driving model, each layout's episodes shared out over them (rows "...,
    reading demonstrations of scenarios 1+2+3+5")."""
    if experiment not in STAGE2:
        raise ValueError(f"experiment must be one of {STAGE2}, got {experiment!r}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 10 ** 8):
        raise ValueError(f"steps must be an integer in [1, 1e8], got {steps!r}")
    bc_weight, hw = check_bc_weight(bc_weight), check_history_weight(history_weight)
    if experiment == "datasets" and hw:
        raise ValueError(f"history_weight: datasets trains no MAIGDT; got {history_weight!r}")
    if not isinstance(action_tokens, bool) or (experiment == "datasets" and not action_tokens):
        raise ValueError(f"action_tokens must be True or False (False: not for datasets, which trains no MAIGDT), "
                         f"got {action_tokens!r}")
    na = action_tokens
    if not isinstance(shipped_sources, bool):
        raise ValueError(f"shipped_sources must be True or False, got {shipped_sources!r}")
    if shipped_sources and not any(shipped_source(d, True) for d in plan(experiment, quick).datasets):
        from fisher.learn.pretrained import available_pretrained
        have = ", ".join(f"{a} scenario {s} N = {n}" for a, s, n in available_pretrained()
                         if a in DATASET_SOURCES.values())
        raise ValueError(f"shipped_sources: no dataset of {experiment} has a shipped source policy (shipped: "
                         f"{have})")
    if not isinstance(safety_filter, bool) or (safety_filter and experiment not in ("table2", "table3")):
        raise ValueError(f"safety_filter must be True or False (True: table2 and table3 only, whose scenarios have "
                         f"obstacles and danger time), got {safety_filter!r} for {experiment}")
    dagger = check_dagger(dagger, experiment)
    chain = DaggerChain.from_options(dagger, quick, dagger_steps, dagger_correction_weight, dagger_label_separation_m,
                                     dagger_labeller, dagger_scenarios, dagger_demos)
    if dagger and algorithms is not None and "maigdt" not in algorithms:
        raise ValueError(f"dagger: iterations of the FISHER (maigdt) models, but algorithms {sorted(algorithms)} "
                         "trains none")
    if experiment == "datasets" and seeds is not None:
        raise ValueError(f"seeds (--seeds): datasets takes none, its source runs are seed 0; got {seeds!r}")
    ns, ss = _grid(experiment, quick, agents, seeds)
    learners = LEARNERS[experiment]
    if algorithms is not None and (not algorithms or not set(algorithms) <= set(learners)):
        raise ValueError(f"algorithms must be a non-empty subset of {list(learners)} for {experiment}, "
                         f"got {sorted(algorithms)}")
    learners = [a for a in learners if algorithms is None or a in algorithms]
    episodes = 1 if quick else (10 if experiment == "table3" else 5)
    experts = ("apf",) if quick else ("apf", "mpc")
    sources, offline, evals, datasets = [], [], [], []
    if experiment == "datasets":
        kinds = [kind for kind, source in DATASET_SOURCES.items() if source in learners]
        datasets = [DataSpec(kind, s, n) for n in ns for kind in kinds for s in _train_scenarios(quick)]
    elif experiment == "fig8":
        for n in ns:
            for kind in DATASET_SOURCES:
                for algo in learners:
                    offline += [OfflineSpec(algo, (DataSpec(kind, "1", n),), "1", n, s, hw if algo == "maigdt" else 0.0,
                                            na or algo != "maigdt") for s in ss]
        # The trajectory figure: seed ss[0] of each learner on the expert data.
        evals = [EvalSpec(f"{o.algorithm.upper()} ({o.data[0].kind})", f"offline:{o.name}", "1", o.n_agents,
                          seed=o.seed, episodes=1) for o in offline if o.seed == ss[0]]
    elif experiment == "fig9":
        for n in ns:  # (learners is ("maigdt",): the filter is only checked)
            data = (DataSpec("expert", "2-cw", n), DataSpec("expert", "2-ccw", n))
            for s in ss:
                o = OfflineSpec("maigdt", data, "2-cw", n, s, hw, na)
                offline.append(o)
                evals += [EvalSpec("FISHER", f"offline:{o.name}", task, n, seed=s, demo=task, episodes=episodes)
                          for task in ("2-cw", "2-ccw")]
            evals += [EvalSpec("APF", "apf", task, n, episodes=episodes) for task in ("2-cw", "2-ccw")]
    elif experiment == "table2":
        conditions = CONDITIONS
        for n in ns:
            for cond in EXPERT_CONDITIONS:
                evals += [EvalSpec(e.upper(), e, "4", n, cond, episodes=episodes) for e in experts]
            if n == 2 and "sac-ctde" in learners:
                for setting in SAC_SETTINGS:
                    for s in ss:
                        spec = RunSpec("table2", "sac-ctde", "4", 2, s, 0, quick, source_episodes(quick),
                                       reward_setting=setting)
                        sources.append(spec)
                        evals += [EvalSpec(f"SAC+CTDE ({setting})", f"run:{spec.name}", "4", 2, cond, s,
                                           episodes=episodes) for cond in conditions]
            for s in (ss if "maigdt" in learners else ()):
                runs = _fisher(n, s, quick, hw, na, dagger, chain)
                offline += runs
                for label, o in _fisher_rows(runs):
                    evals += [EvalSpec(label, f"offline:{o.name}", "4", n, cond, s, demo="4", episodes=episodes)
                              for cond in conditions]
    else:  # table3
        for n in ns:
            for g in ("G1", "G2"):
                evals.append(EvalSpec("APF", "apf", g, n, episodes=episodes))
                for s in ss:
                    runs = _fisher(n, s, quick, hw, na, dagger, chain)
                    offline += [o for o in runs if o not in offline]
                    evals += [EvalSpec(label, f"offline:{o.name}", g, n, seed=s, demo="choice", episodes=episodes)
                              for label, o in _fisher_rows(runs)]
    if safety_filter:
        evals += [dataclasses.replace(e, label=f"{e.label} + CBF filter", safety_filter=True)
                  for e in evals if e.policy.startswith("offline:maigdt")]
    datasets = list(dict.fromkeys(datasets + [d for o in offline for d in o.data]))
    shipped = tuple(d.name for d in datasets if shipped_source(d, shipped_sources) is not None)
    trained = [_source(d, quick, bc_weight) for d in datasets if d.name not in shipped]
    sources = list({r.name: r for r in trained + sources}.values())
    return Plan(experiment, quick, tuple(sources), tuple(datasets), tuple(offline), tuple(evals), bc_weight,
                offline_steps(quick, steps), hw, na, dagger, chain, shipped_sources, shipped_names=shipped)


def _fisher_rows(runs: list[OfflineSpec]) -> list[tuple[str, OfflineSpec]]:
    """The evaluated FISHER models of one (N, seed): the paper's and, with DAgger, its last iteration."""
    last = runs[-1]
    if len(runs) == 1:
        return [("FISHER", runs[0])]
    return [("FISHER", runs[0]), (last.chain.row_label(last.dagger), last)]


# --------------------------------------------------------------------------------------------------
# The tasks (module-level functions: the backends pickle them by name).


def collect_one(source: str, algorithm: str, expert: str, data_doc: dict, path: str, episodes: int) -> str:
    """Record ``episodes`` deterministic episodes of a trained ``algorithm`` source policy (a run
    folder, or ``shipped:FILE`` of the installed package, whose digest must be the one in ``expert``)
    as a dataset whose ``expert`` is ``expert`` (skipped when ``path`` already holds them all)."""
    from fisher.data.dataset import holds_episodes, record_dataset
    from fisher.learn.policy import load_policy
    from fisher.sim.env import make_env
    d = DataSpec(**data_doc)
    p = Path(path)
    which = _dataset_identity(d, episodes, expert)
    from fisher.experiments.locks import task_lock
    with task_lock(p):
        if holds_episodes(p, **which):
            return path
        from fisher.policies import one_inference_thread
        env = make_env(d.scenario, d.n_agents, sim="sim2", randomize=True)
        if source.startswith("shipped:"):
            from fisher.learn.pretrained import pretrained_folder
            from fisher.learn.runfiles import file_digest
            file = pretrained_folder() / source.removeprefix("shipped:")
            if not file.is_file() or not expert.endswith("@" + file_digest(file)[:12]):
                raise ValueError(f"{file}: missing or not the shipped file of {expert!r} (another fisher version?)")
            source = str(file)
        policy = load_policy(source, name=f"{algorithm}:{source}")
        if policy.meta["algorithm"] != algorithm:
            raise ValueError(f"{source}: a {policy.meta['algorithm']} policy, not the {algorithm} source of {d.name}")
        one_inference_thread()
        record_dataset(env, policy, which["seeds"], scenario=d.scenario, expert=expert, randomize=True, path=p,
                       progress=False)
    return path


def layout_episodes(quick: bool, n_layouts: int) -> list[int]:
    """Relabelled episodes per scenario of an iteration spread over ``n_layouts`` scenarios: the
    iteration's episodes shared out evenly (the first ones take the remainder), and at least one each
    (so the quick profile's single episode becomes one per scenario)."""
    total = dagger_episodes(quick)
    return [max(1, total // n_layouts + (i < total % n_layouts)) for i in range(n_layouts)]


def dagger_identity(spec: OfflineSpec, quick: bool, driver_digest: str, layout: str | None = None,
                    demo: str | None = None) -> dict:
    """What a complete relabelled dataset of ``spec``'s newest DAgger iteration (k = spec.dagger)
    on the layouts of scenario ``layout`` (None: the first of ``spec.dagger_layouts``), its driver
    reading scenario ``demo``'s first APF demonstration (None: the first of the chain's ``demos``, or,
    without them, the default conditioning), holds (:func:`fisher.data.dataset.holds_episodes`'s
    arguments): the episodes of iteration k's layouts, driven by the model of iteration k - 1 whose
    policy file has ``driver_digest``, and labelled through the CBF filter with the spec's AUV spacing:
    the driver's own actions, or the spec's labeller's.  Spread over several files
    (``spec.dagger_units``), iteration k's seeds are cut into one block each."""
    k = spec.dagger
    if k < 1:
        raise ValueError(f"dagger_identity: {spec.name} is no DAgger iteration (dagger = {k})")
    units = spec.dagger_units
    unit = (units[0][0] if layout is None else layout, units[0][1] if demo is None else demo)
    if unit not in units:
        raise ValueError(f"dagger_identity: (layout, demo) must be one of {list(units)} for {spec.name}, got {unit!r}")
    counts = layout_episodes(quick, len(units))
    i = units.index(unit)
    start, episodes = DAGGER_SEED + DAGGER_SEED_STRIDE * (k - 1) + sum(counts[:i]), counts[i]
    return dict(episodes=episodes, seeds=range(start, start + episodes), scenario=unit[0],
                n_agents=spec.n_agents, expert=spec.chain.labels_source(spec.driver.name, driver_digest, unit[1]))


def _offline_spec(doc: dict) -> OfflineSpec:
    """An OfflineSpec back from its ``dataclasses.asdict`` form (a task's argument)."""
    chain = doc["chain"]
    return OfflineSpec(**dict(doc, data=tuple(DataSpec(**d) for d in doc["data"]),
                              chain=DaggerChain(**dict(chain, scenarios=tuple(chain["scenarios"]),
                                                       demos=tuple(chain["demos"])))))


def dagger_labeller(spec: OfflineSpec, own_policy):
    """The labeller of ``spec``'s DAgger episodes through the CBF filter, whose AUV spacing is the
    chain's ``label_separation_m``: for labeller "self" the policy ``own_policy()`` returns (a copy of
    the driving model; called only then), else the chain's labeller."""
    from fisher.experts.safety import SafetyFilter
    from fisher.policies import make_policy
    c = spec.chain
    policy = own_policy() if c.labeller == "self" else make_policy(c.labeller, "sim2")
    return SafetyFilter(policy, SafetyFilterConfig(separation_m=c.label_separation_m))


def collect_dagger_one(spec_doc: dict, quick: bool, out: str, layout: str | None = None,
                       demo: str | None = None) -> str:
    """Record the relabelled episodes of the newest DAgger iteration k of the run ``spec_doc`` on the
    layouts of scenario ``layout``, its driver reading scenario ``demo``'s demonstration (one of its
    ``dagger_units``; None: as :func:`dagger_identity`) in ``OUT/datasets/``
    (:meth:`OfflineSpec.iteration_datasets`; skipped when the file already holds them all).

    The finished run of iteration k - 1 drives on iteration k's randomised layouts, conditioned on
    the first APF demonstration of ``demo``, or without one on the demonstration its run carries (on
    the run's own scenario) or the first APF demonstration of ``layout``; each visited state is labelled with the same
    model's action through the CBF safety filter (:class:`fisher.experts.dagger.Relabelled`;
    its AUV spacing the chain's ``label_separation_m``), which differs from the applied one only where a barrier
    condition would fail, or with the chain's ``labeller``'s action through it.  The demonstration's
    states go with every episode, so that training reads z from what the driver read.  RuntimeError if
    the driving run has not finished."""
    from fisher.data.dataset import holds_episodes, record_dataset
    from fisher.experiments.locks import task_lock
    from fisher.experts.dagger import Relabelled
    from fisher.learn.offline import run_finished
    from fisher.learn.policy import POLICY_FILE
    from fisher.learn.runfiles import file_digest
    from fisher.policies import make_policy, one_inference_thread
    from fisher.sim.env import make_env
    spec = _offline_spec(spec_doc)
    driver = Path(out) / "runs" / spec.driver.name
    if not run_finished(driver):
        raise RuntimeError(f"DAgger iteration {spec.dagger} of {spec.name}: its driver {driver} has not finished")
    units = spec.dagger_units
    unit = (units[0][0] if layout is None else layout, units[0][1] if demo is None else demo)
    which = dagger_identity(spec, quick, file_digest(driver / POLICY_FILE), *unit)
    layout, demo = unit
    path = Path(out) / "datasets" / spec.iteration_datasets(spec.dagger)[units.index(unit)]

    def conditioned():
        if demo is None and layout == spec.scenario:
            return make_policy(f"maigdt:{driver}")
        from fisher.data.dataset import load_dataset
        from fisher.learn.maigdt import MAIGDTPolicy, load_maigdt
        shown = load_dataset(_demo_file(Path(out), demo or layout, spec.n_agents)).episodes[0]
        return MAIGDTPolicy(load_maigdt(driver / POLICY_FILE)[0], shown, name=f"maigdt:{driver}")

    with task_lock(path):
        if holds_episodes(path, **which):
            return str(path)
        env = make_env(which["scenario"], which["n_agents"], sim="sim2", randomize=True)
        model = conditioned()
        labeller = dagger_labeller(spec, conditioned)
        policy = Relabelled(model, labeller, conditioning=model.demo)
        one_inference_thread()
        record_dataset(env, policy, which["seeds"], scenario=which["scenario"], expert=which["expert"],
                       randomize=True, path=path, progress=False, labels="expert_action")
    return str(path)


def _offline_configs(spec: OfflineSpec, quick: bool, demo_path: str | None, steps: int | None = None,
                     init_path: str | None = None):
    from fisher.learn.cql import CQLConfig
    from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
    from fisher.learn.offline import OfflineConfig
    from fisher.learn.sac import SACConfig
    if spec.algorithm == "maigdt":
        model = MAIGDTConfig(**(dict(embed=32, layers=1, context=8) if quick else {}),
                             history_weight=spec.history_weight, action_tokens=spec.action_tokens)
        learner = MAIGDTOfflineConfig(model=model, demo=demo_path, init=init_path,
                                      correction_weight=spec.chain.correction_weight)
    elif spec.algorithm == "cql":
        learner = CQLConfig(sac=SACConfig(hidden=16, batch_size=32)) if quick else CQLConfig()
    else:
        raise ValueError(f"offline algorithm must be maigdt or cql here, got {spec.algorithm!r}")
    every = 20 if quick else 1000
    cfg = OfflineConfig(scenario=spec.scenario, n_agents=spec.n_agents, steps=offline_steps(quick, steps),
                        seed=spec.seed, eval_every=every, checkpoint_every=every,
                        eval_episodes=1 if quick else 5)
    return learner, cfg


def offline_one(spec_doc: dict, quick: bool, run_dir: str, dataset_paths: list[str], demo_path: str | None,
                reference: dict, steps: int | None = None, init_path: str | None = None) -> list[dict]:
    """Train (or resume, or read back) one offline run (from the model of ``init_path`` where given);
    returns its log rows."""
    from fisher.learn.evaluate import NormalisedReward
    from fisher.learn.offline import train_offline_to_end
    from fisher.experiments.locks import task_lock
    spec = _offline_spec(spec_doc)
    learner, cfg = _offline_configs(spec, quick, demo_path, steps, init_path)
    with task_lock(run_dir):
        return train_offline_to_end(learner, cfg, dataset_paths, run_dir, NormalisedReward(**reference))


def winding_rad(record) -> float:
    """Signed angle (rad) the team's centroid sweeps round the first obstacle's centre (counter-
    clockwise positive); 0 without obstacles."""
    if record.n_obstacles == 0:
        return 0.0
    rel = record.auv_state[:, :, :2].mean(axis=1) - record.obstacles[0, :2]
    return float(np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))[[0, -1]] @ np.array([-1.0, 1.0]))


def _build_policy(spec: EvalSpec, out: Path):
    policy = _unfiltered_policy(spec, out)
    if spec.safety_filter:
        from fisher.experts.safety import SafetyFilter
        return SafetyFilter(policy)
    return policy


def _unfiltered_policy(spec: EvalSpec, out: Path):
    from fisher.policies import make_policy
    kind, _, name = spec.policy.partition(":")
    if kind == "mpc":
        # Iteration limits only: with the real-time deadline a row would measure the machine's load
        # (solves cut short when other jobs share the cores), and it is cached for good.
        from fisher.experts.mpc import MPCConfig, MPCPolicy
        return MPCPolicy(MPCConfig(solve_time_fraction=None))
    if kind == "apf":
        return make_policy(kind)
    run = out / "runs" / name
    if kind == "run":
        algorithm = json.loads((run / "config.json").read_text())["algorithm"]
        return make_policy(f"{algorithm}:{run}")
    algorithm = name.split("_")[0]
    if algorithm != "maigdt" or spec.demo is None:
        return make_policy(f"{algorithm}:{run}")
    from fisher.data.dataset import load_dataset
    from fisher.learn.maigdt import MAIGDTPolicy, load_maigdt
    from fisher.learn.policy import POLICY_FILE
    model, _ = load_maigdt(run / POLICY_FILE)
    if spec.demo == "choice":
        from fisher.learn.demo_choice import DemonstrationChoicePolicy
        library = [rec for s in TRAIN_SCENARIOS for rec in load_dataset(_demo_file(out, s, spec.n_agents)).episodes]
        return DemonstrationChoicePolicy(model, library, name="FISHER")
    return MAIGDTPolicy(model, load_dataset(_demo_file(out, spec.demo, spec.n_agents)).episodes[0], name="FISHER")


def _demo_file(out: Path, scenario: str, n_agents: int) -> Path:
    """The APF demonstrations of (scenario, N) in OUT/demos (made before the tasks run)."""
    hits = sorted((out / "demos").glob(f"demos_{scenario}_n{n_agents}_apf_*.npz"))
    hits = [h for h in hits if "_first" not in h.name]
    if not hits:
        raise ValueError(f"{out / 'demos'}: no APF demonstrations of scenario {scenario} with N = {n_agents}")
    return hits[0]


def evaluate_one(spec_doc: dict, out_dir: str) -> dict:
    """The six metrics of every episode of one :class:`EvalSpec` (cached in OUT/evals/NAME.json)."""
    from fisher.experiments.locks import task_lock
    spec = EvalSpec(**spec_doc)
    out = Path(out_dir)
    folder = out / "evals"
    folder.mkdir(exist_ok=True)
    path = folder / f"{spec.name}.json"
    with task_lock(path):
        if (doc := cached_eval(spec, out)) is not None:
            return doc
        return _evaluate(spec, out, path)


def _policy_digest(spec: EvalSpec, out: Path) -> str | None:
    """sha256 of the policy file an evaluation runs (None for the experts, which have none)."""
    kind, _, name = spec.policy.partition(":")
    if kind in ("apf", "mpc"):
        return None
    from fisher.learn.policy import POLICY_FILE
    path = Path(out) / "runs" / name / POLICY_FILE
    st = path.stat()
    return _digest(str(path.resolve()), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=256)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    """file_digest, once per file version (a table checks every row's policy file)."""
    from fisher.learn.runfiles import file_digest
    return file_digest(path)


def cached_eval(spec: EvalSpec, out: Path) -> dict | None:
    """The finished evaluation OUT/evals/NAME.json of ``spec``, or None: none yet, or one of another
    policy file than the run holds now (retrained since).  A file written before evaluations
    carried the digest counts while it is newer than the policy file."""
    path = Path(out) / "evals" / f"{spec.name}.json"
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    kind, _, name = spec.policy.partition(":")
    if kind in ("apf", "mpc"):
        return doc
    from fisher.learn.policy import POLICY_FILE
    policy = Path(out) / "runs" / name / POLICY_FILE
    if not policy.is_file():
        return None
    if "policy_sha256" in doc:
        return doc if doc["policy_sha256"] == _policy_digest(spec, Path(out)) else None
    return doc if path.stat().st_mtime_ns >= policy.stat().st_mtime_ns else None


def episode_row(record, seed: int) -> dict:
    """One evaluated episode as the experiments store it: the six metrics of ``record``, its seed,
    steps, ending and winding angle (rad) round the nearest obstacle."""
    from fisher.eval.metrics import metrics
    return dict(metrics(record), seed=seed, steps=record.n_steps, ending=record.termination_reason,
                winding_rad=winding_rad(record))


def _evaluate(spec: EvalSpec, out: Path, path: Path) -> dict:
    from fisher.data.rollout import rollout
    from fisher.sim.env import make_env
    from fisher.sim.record import atomic_write
    folder = path.parent
    digest = _policy_digest(spec, out)  # of the file the policy is built from next
    env = make_env(spec.scenario, spec.n_agents, sim="sim2", **condition_overrides(spec.condition))
    from fisher.policies import one_inference_thread
    policy = _build_policy(spec, out)
    one_inference_thread()
    episodes = []
    for k in range(spec.episodes):
        rec = rollout(env, policy, seed=EVAL_SEED + k)
        if k == 0:
            rec.save(folder / f"{spec.name}_first.npz")
        m = episode_row(rec, EVAL_SEED + k)
        chooser = getattr(policy, "policy", policy)  # through a safety filter, to the policy that chose
        if getattr(chooser, "chosen", None) is not None:
            m["demonstration"] = chooser.labels[chooser.chosen]
        if getattr(policy, "interventions", None) is not None:
            m["cbf_interventions"] = policy.interventions
            m["cbf_obstacle_interventions"] = policy.obstacle_interventions
            m["cbf_separation_interventions"] = policy.separation_interventions
        episodes.append(m)
    doc = {"spec": dataclasses.asdict(spec), "policy_sha256": digest, "episodes": episodes}
    with atomic_write(path) as f:
        f.write((json.dumps(doc, indent=1) + "\n").encode())
    return doc


# --------------------------------------------------------------------------------------------------
# Running an experiment.


def _phase(fn, tasks, backend, workers, address, desc, progress, pool):
    results = [None] * len(tasks)
    for k, res in tqdm(map_runs(fn, tasks, backend, workers, address, pool), total=len(tasks), desc=desc,
                       disable=not progress or not tasks, leave=False):
        results[k] = res
    return results


def run_experiment(experiment: str, out, quick: bool = False, backend: str = "local", workers: int = 1,
                   address: str | None = None, *, progress: bool = True, **options) -> dict:
    """Run (or continue) a stage-2 experiment in folder ``out``; writes NAME.csv, NAME.md and NAME.png.
    ``options``: :func:`plan`'s (``agents``, ``seeds``, ``algorithms``: the part of the grid to run;
    the budgets, MAIGDT's added terms, the data's sources, the safety filter and the DAgger chain).
    The outputs show every task of the whole grid done in ``out``.
    Returns {"offline": {run name: log rows}, "evals": {eval name: doc}, "plan": Plan}."""
    p = plan(experiment, quick, **options)
    check_backend(backend, workers, address)
    out = Path(out).resolve()  # the paths stored in run configs do not depend on how OUT was typed
    p = in_folder(p, out)
    check_dataset_sources(p, out)
    out.mkdir(exist_ok=True)
    stamp_folder(out, p.folder_settings())
    for sub in ("runs", "datasets", "evals"):
        (out / sub).mkdir(exist_ok=True)
    n_demos = full_demos(quick)
    # Shared inputs, made here before any task: demonstrations (training MADAC, conditioning MAIGDT,
    # the choice library) and the normalised reward's references.
    needed = {(s.scenario, s.n_agents) for s in p.sources if s.algorithm == "madac"}
    needed |= {(o.scenario, o.n_agents) for o in p.offline if o.algorithm == "maigdt"}
    needed |= {(s, o.n_agents) for o in p.offline for s in o.chain.scenarios + o.chain.demos}
    needed |= {(e.demo, e.n_agents) for e in p.evals if e.demo not in (None, "choice")}
    needed |= {(s, e.n_agents) for e in p.evals if e.demo == "choice" for s in TRAIN_SCENARIOS}
    for scen, n in tqdm(sorted(needed), desc="demonstrations", disable=not progress, leave=False):
        _demos(out, scen, n, n_demos, n_demos)
    # One set of local workers for every phase: each starts (imports, compiles the simulator) once.
    with worker_pool(backend, workers, address) as pool:
        source_tasks = []
        for s in p.sources:
            demos = str(_demo_file(out, s.scenario, s.n_agents)) if s.algorithm == "madac" else None
            source_tasks.append((dataclasses.asdict(s), str(out / "runs" / s.name), demos, _reference(out, s)))
        _phase(run_one, source_tasks, backend, workers, address, "source runs", progress, pool)
        episodes = dataset_episodes(quick)
        data_tasks = [(p.source_task(out, d), DATASET_SOURCES[d.kind], p.expert_label(d), dataclasses.asdict(d),
                       str(out / "datasets" / f"{d.name}.npz"), episodes) for d in p.datasets]
        _phase(collect_one, data_tasks, backend, workers, address, "datasets", progress, pool)
        logs = {}
        for k in range(p.dagger + 1):  # the offline runs, then each DAgger iteration's data and runs
            runs = [o for o in p.offline if o.dagger == k]
            if k:
                tasks = [(dataclasses.asdict(o), quick, str(out), layout, demo) for o in runs
                         for layout, demo in o.dagger_units]
                _phase(collect_dagger_one, tasks, backend, workers, address, f"DAgger {k} data", progress, pool)
            offline_tasks = []
            for o in runs:
                ref_spec = RunSpec("stage2", "madac", o.scenario, o.n_agents, 0, n_demos, quick, 1)
                demo = str(_demo_file(out, o.scenario, o.n_agents)) if o.algorithm == "maigdt" else None
                paths = [str(out / "datasets" / f"{d.name}.npz") for d in o.data]
                paths += [str(out / "datasets" / f) for f in o.dagger_datasets()]
                init = init_file(o, out)
                offline_tasks.append((dataclasses.asdict(o), quick, str(out / "runs" / o.name), paths, demo,
                                      _reference(out, ref_spec), run_steps(o, p.steps), init and str(init)))
            desc = f"DAgger {k} runs" if k else "offline runs"
            logs |= dict(zip([o.name for o in runs],
                             _phase(offline_one, offline_tasks, backend, workers, address, desc, progress, pool)))
        docs = _phase(evaluate_one, [(dataclasses.asdict(e), str(out)) for e in p.evals], backend, workers, address,
                      "evaluations", progress, pool)
    result = {"plan": p, "offline": logs,
              "evals": {e.name: doc for e, doc in zip(p.evals, docs)}}
    from fisher.experiments import stage2_outputs
    full = in_folder(plan(experiment, quick, **_whole_grid(options)), out)
    stage2_outputs.write(experiment, out, completed(out, full, result), quick)
    return result


def unshown_dagger(out, p: Plan) -> int:
    """The most DAgger iterations beyond ``p.dagger`` of which OUT/runs holds a run of one of the
    plan's FISHER models in the plan's chain (0: none): rows a table of this plan leaves out."""
    bases = [o for o in p.offline if o.algorithm == "maigdt" and o.dagger == 0]
    return max((k for o in bases for k in range(p.dagger + 1, MAX_DAGGER + 1)
                if (Path(out) / "runs" / dataclasses.replace(o, dagger=k, chain=p.chain).name).is_dir()),
               default=0)


def unmatched_runs(out, p: Plan) -> list[str]:
    """The offline runs in OUT/runs of the plan's learners when the folder holds none of the plan's
    own (else empty): a table of this plan would show none of them, as when the options the runs
    were made with (MAIGDT's, DAgger's: not stamped on the folder) were not given again."""
    runs = Path(out) / "runs"
    if not p.offline or any((runs / o.name).is_dir() for o in p.offline) or not runs.is_dir():
        return []
    prefixes = tuple(sorted({f"{o.algorithm}_" for o in p.offline}))
    return sorted(d.name for d in runs.iterdir() if d.is_dir() and d.name.startswith(prefixes))


def report_experiment(experiment: str, out, quick: bool = False, **options) -> dict | None:
    """Write NAME.csv, NAME.md and NAME.png from the tasks of ``experiment`` done in ``out`` and return
    what they show (as :func:`completed`); trains and evaluates nothing, and writes nothing (None)
    where nothing the outputs show is done yet.  ``options``: :func:`plan`'s but the grid's parts
    (``agents``, ``seeds``, ``algorithms``): the outputs are the whole grid's."""
    out = Path(out).resolve()
    if grid := [k for k in ("agents", "seeds", "algorithms") if k in options]:
        raise ValueError(f"{', '.join(grid)}: report_experiment writes the outputs of the whole grid")
    full = in_folder(plan(experiment, quick, **options), out)
    shown = completed(out, full, {"offline": {}, "evals": {}})
    p = shown["plan"]
    done = {"fig8": bool(p.offline), "fig9": any(e.label == "FISHER" for e in p.evals),
            "datasets": any(finished_dataset(out, d, p) is not None for d in p.datasets)
            }.get(experiment, bool(p.evals))  # what each writer needs at least
    if not done:
        return None
    from fisher.experiments import stage2_outputs
    stage2_outputs.write(experiment, out, shown, quick)
    return shown


def _whole_grid(options: dict) -> dict:
    """:func:`plan`'s options less the choice of a part of the grid."""
    return {k: v for k, v in options.items() if k not in ("agents", "seeds", "algorithms")}


def completed(out: Path, full: Plan, result: dict) -> dict:
    """What the outputs show: every task of the ``full`` plan that is done in ``out`` (by this call,
    in ``result``, or earlier or by another process sharing the folder), so that a call for part
    of the grid (``--agents``, ``--seeds``, ``--algorithms``) writes the whole table done so far."""
    from fisher.learn.offline import finished_rows
    offline, evals = dict(result["offline"]), dict(result["evals"])
    for o in full.offline:
        if o.name in offline:
            continue
        # Only whether a demonstration is given counts in the comparison, not where it lies.
        configs = _offline_configs(o, full.quick, "demo" if o.algorithm == "maigdt" else None,
                                   run_steps(o, full.steps), init_file(o, out) and "init")
        if (rows := finished_rows(out / "runs" / o.name, *configs)) is not None:
            offline[o.name] = rows
    for e in full.evals:
        if e.name not in evals and (doc := cached_eval(e, out)) is not None:
            evals[e.name] = doc
    shown = dataclasses.replace(full, offline=tuple(o for o in full.offline if o.name in offline),
                                evals=tuple(e for e in full.evals if e.name in evals))
    return {"plan": shown, "offline": offline, "evals": evals}


def mean_std(values) -> tuple[float, float]:
    """Mean and population std of values, as :func:`fisher.eval.metrics.aggregate` gives them
    (all inf: inf and 0; a mix of inf and finite: nan std)."""
    from fisher.eval.metrics import aggregate
    agg = aggregate({"v": float(v)} for v in values)
    return agg["v"], agg["v_std"]
