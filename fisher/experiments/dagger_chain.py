"""The settings a chain of DAgger iterations shares (table2, table3; not in the paper).

In iteration k a FISHER model of iteration k - 1 drives randomised layouts, every visited state is
labelled through the CBF safety filter, and a model is trained on the data so far
(:mod:`fisher.experiments.stage2`).  :class:`DaggerChain` holds what every iteration of one chain
shares: how each model is trained (afresh, or fine-tuned), how its windows are drawn, how the
states are labelled, on which layouts, and which demonstrations condition the driving model there.
The iteration count k stays apart, since the runs of one chain differ in it alone.  The runs' and
files' name tags, the tables' row labels and the flags that give a chain back are made here.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fisher.experiments.names import DAGGER_LABELLERS, QUICK_TRAIN_SCENARIOS, TRAIN_SCENARIOS
from fisher.experts.safety import SafetyFilterConfig

LABEL_SEPARATION_M = SafetyFilterConfig.separation_m  # the labelling filter's AUV spacing unless set (m)
MAX_FINE_TUNE_STEPS = 10 ** 8


@dataclass(frozen=True)
class DaggerChain:
    """What every DAgger iteration of a chain shares; the default is the first one measured (each model
    trained afresh, windows drawn uniformly, the model's own actions through the filter as labels,
    on its own scenario's layouts).  Built from user input by :meth:`from_options`."""

    steps: int = 0  # each iteration fine-tunes the previous model for this many gradient steps (0: afresh)
    # Windows whose label the filter changed are drawn this many times as often (1: uniform).
    correction_weight: float = 1.0
    label_separation_m: float = LABEL_SEPARATION_M  # the labelling filter's spacing of look-ahead points (m)
    labeller: str = "self"  # whose action the filter labels with (DAGGER_LABELLERS)
    # The training scenarios whose layouts each iteration's episodes are spread over, each conditioned on
    # its scenario's first APF demonstration (sorted; empty: the run's own scenario alone).
    scenarios: tuple[str, ...] = ()
    # The training scenarios whose first APF demonstration conditions the driving model, each layout's
    # episodes shared out over them (sorted; empty: on the run's own scenario the demonstration its run
    # carries, on another the first APF demonstration of that scenario).  A demonstration of another
    # map than the episode's is what Table III's models read.
    demos: tuple[str, ...] = ()

    def __post_init__(self):
        for field, s in (("scenarios", self.scenarios), ("demos", self.demos)):
            if not (isinstance(s, tuple) and s == tuple(sorted(set(s))) and set(s) <= set(TRAIN_SCENARIOS)):
                raise ValueError(f"DaggerChain: {field} must be a sorted tuple of distinct scenarios of "
                                 f"{list(TRAIN_SCENARIOS)} (empty: the run's own), got {s!r}")
        if self.labeller not in DAGGER_LABELLERS:
            raise ValueError(f"DaggerChain: labeller must be one of {list(DAGGER_LABELLERS)}, got {self.labeller!r}")
        # A correction is a window whose label differs from the applied action: the filter's change to
        # the driver's own action.  Another labeller's action differs from the applied one almost
        # everywhere, so the weight would fall on nearly every DAgger window.
        if self.correction_weight != 1.0 and self.labeller != "self":
            raise ValueError(f"dagger_correction_weight: only with the labeller 'self' (a correction is the CBF "
                             f"filter's change to the driver's own action; labeller {self.labeller!r} labels with "
                             f"another action almost everywhere), got {self.correction_weight:g}")

    def settings(self) -> dict:
        """The settings that differ from the default chain's, by field name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(DaggerChain, f.name)}

    @classmethod
    def from_options(cls, dagger: int, quick: bool = False, steps=0, correction_weight=1.0,
                     label_separation_m=LABEL_SEPARATION_M, labeller="self", scenarios=(), demos=(),
                     scenario: str = "4") -> "DaggerChain":
        """The chain of :func:`fisher.experiments.stage2.plan`'s ``dagger_*`` options, or a ValueError
        naming the option and its allowed values; every setting but the default needs ``dagger`` >= 1
        iterations.  ``scenarios`` equal to the runs' own ``scenario`` alone is the default (empty)."""
        chain = cls(_check_steps(steps), _check_correction_weight(correction_weight),
                    _check_separation(label_separation_m), _check_labeller(labeller),
                    _check_scenarios(scenarios, quick, scenario), _check_demos(demos, quick))
        if not dagger and (given := chain.settings()):
            field, value = next(iter(given.items()))  # the options are the fields' names, prefixed dagger_
            raise ValueError(f"dagger_{field}: a setting of the DAgger iterations; give dagger >= 1 with it "
                             f"(got {value!r}, dagger 0)")
        return chain

    def layouts(self, scenario: str) -> tuple[str, ...]:
        """The scenarios of the iterations' layouts for runs on ``scenario``."""
        return self.scenarios or (scenario,)

    def units(self, scenario: str) -> tuple[tuple[str, str | None], ...]:
        """An iteration's files for runs on ``scenario``, as (layouts' scenario, demonstration's
        scenario or None for the default conditioning), in the order their seeds are handed out."""
        return tuple((layout, demo) for layout in self.layouts(scenario) for demo in (self.demos or (None,)))

    def tag(self) -> str:
        """The run names' tag of the chain: fine-tuning steps, correction weight, then :meth:`labels_tag`."""
        return (f"ft{self.steps}" if self.steps else "") + \
            (f"cw{self.correction_weight:g}" if self.correction_weight != 1.0 else "") + self.labels_tag()

    def labels_tag(self) -> str:
        """The name tag of the labels and their layouts: all the first iteration's files depend on
        (its driver is the model without DAgger, shared by every chain)."""
        sep = f"sep{self.label_separation_m:g}" if self.label_separation_m != LABEL_SEPARATION_M else ""
        on = f"on{'+'.join(self.scenarios)}" if self.scenarios else ""
        dm = f"dm{'+'.join(self.demos)}" if self.demos else ""
        return sep + DAGGER_LABELLERS[self.labeller] + on + dm

    def labels_source(self, driver: str, driver_digest: str, demo: str | None = None) -> str:
        """The ``expert`` a relabelled dataset records: the driving run ``driver`` (its policy file's
        SHA-256 ``driver_digest``), the demonstration's scenario where :attr:`demos` chose it, the
        labelling filter's spacing where not its own, and the labeller."""
        sep = f" (separation {self.label_separation_m:g} m)" if self.label_separation_m != LABEL_SEPARATION_M else ""
        labeller = f"maigdt:{driver}" if self.labeller == "self" else self.labeller
        read = f" reading scenario {demo}'s APF demonstration" if demo is not None else ""
        return f"maigdt:{driver}@{driver_digest[:12]}{read} labelled by cbf{sep}:{labeller}"

    def row_label(self, k: int) -> str:
        """The tables' row label of FISHER's models after k iterations of this chain."""
        parts = [f"K = {k}"]
        parts += [f"fine-tuned {self.steps} steps"] if self.steps else []
        parts += [f"corrections x {self.correction_weight:g}"] if self.correction_weight != 1.0 else []
        parts += [f"labels keep {self.label_separation_m:g} m apart"] \
            if self.label_separation_m != LABEL_SEPARATION_M else []
        parts += [f"labelled by {self.labeller}"] if self.labeller != "self" else []
        parts += [f"on layouts of scenarios {'+'.join(self.scenarios)}"] if self.scenarios else []
        parts += [f"reading demonstrations of scenarios {'+'.join(self.demos)}"] if self.demos else []
        return f"FISHER + DAgger ({', '.join(parts)})"

    def flags(self) -> str:
        """The ``fisher reproduce`` options that give this chain (empty for the default)."""
        return "".join((f" --dagger-steps {self.steps}" if self.steps else "",
                        f" --dagger-correction-weight {self.correction_weight:g}"
                        if self.correction_weight != 1.0 else "",
                        f" --dagger-label-separation {self.label_separation_m:g}"
                        if self.label_separation_m != LABEL_SEPARATION_M else "",
                        f" --dagger-labeller {self.labeller}" if self.labeller != "self" else "",
                        f" --dagger-scenarios {','.join(self.scenarios)}" if self.scenarios else "",
                        f" --dagger-demos {','.join(self.demos)}" if self.demos else ""))


def _check_steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, int) or not 0 <= steps <= MAX_FINE_TUNE_STEPS:
        raise ValueError(f"dagger_steps must be an integer in [0, 1e8] (0: each iteration trained afresh), got "
                         f"{steps!r}")
    return steps


def _check_correction_weight(weight) -> float:
    from fisher.learn.buffers import check_correction_weight
    try:
        return check_correction_weight(weight)
    except ValueError as e:
        raise ValueError(f"dagger_{e}") from None


def _check_separation(separation_m) -> float:
    if isinstance(separation_m, bool) or not isinstance(separation_m, (int, float)) or \
            not np.isfinite(separation_m) or not 1.0 <= separation_m < 30.0:
        raise ValueError(f"dagger_label_separation_m must be a number of metres in [1, 30) (default "
                         f"{LABEL_SEPARATION_M:g}: the CBF filter's), got {separation_m!r}")
    return float(separation_m)


def _check_labeller(labeller) -> str:
    if not isinstance(labeller, str) or labeller not in DAGGER_LABELLERS:
        raise ValueError(f"dagger_labeller must be one of {list(DAGGER_LABELLERS)} (default 'self': the driving "
                         f"model's own action through the CBF filter), got {labeller!r}")
    return labeller


def _training_scenarios(option: str, value, quick: bool, what: str) -> tuple[str, ...]:
    """``value`` as a sorted tuple of distinct training scenarios, or a ValueError naming ``option``."""
    allowed = QUICK_TRAIN_SCENARIOS if quick else TRAIN_SCENARIOS
    items = tuple(value) if isinstance(value, (list, tuple)) else None
    if items is None or not all(isinstance(s, str) for s in items) or not set(items) <= set(allowed) or \
            len(set(items)) != len(items):
        raise ValueError(f"{option} must be distinct scenarios of {list(allowed)} ({what}"
                         f"{' in the quick profile' if quick else ''}), got {value!r}")
    return tuple(sorted(items))


def _check_scenarios(scenarios, quick: bool, scenario: str) -> tuple[str, ...]:
    items = _training_scenarios("dagger_scenarios", scenarios, quick, "stage 2's training scenarios")
    return () if items == (scenario,) else items


def _check_demos(demos, quick: bool) -> tuple[str, ...]:
    return _training_scenarios("dagger_demos", demos, quick,
                               "whose first APF demonstrations condition the DAgger episodes")
