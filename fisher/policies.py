"""Policies by name: one registry turns a spec string into a policy.

A spec is ``NAME`` or ``NAME:ARGUMENT``: ``pursuit``, ``apf``, ``mpc`` now,
and the learned policies (``madac:RUN``, ``maigdt:pretrained``) as the
learning stages register theirs.  ``fisher simulate``, ``compare`` and
``demos`` build every controller through :func:`make_policy`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from fisher.protocol import Policy
from fisher.sim.names import SIMS


@dataclass(frozen=True)
class PolicyEntry:
    """How to build one kind of policy.  ``build(argument, sim) -> Policy``;
    ``argument`` is the text after the colon (None without one)."""

    name: str
    build: Callable[[str | None, str], Policy]
    sims: tuple[str, ...]
    argument: str | None  # what the argument means, None if the policy takes none
    summary: str


_REGISTRY: dict[str, PolicyEntry] = {}


def register_policy(entry: PolicyEntry) -> None:
    """Add a kind of policy to the registry (a name may be registered once)."""
    if not entry.name or ":" in entry.name:
        raise ValueError(f"policy name must be non-empty and without ':', got {entry.name!r}")
    if entry.name in _REGISTRY:
        raise ValueError(f"policy {entry.name!r} is already registered")
    bad = [s for s in entry.sims if s not in SIMS]
    if bad or not entry.sims:
        raise ValueError(f"policy {entry.name!r}: sims must be a non-empty subset of {SIMS}, got {entry.sims}")
    _REGISTRY[entry.name] = entry


def policy_names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def policy_entry(name: str) -> PolicyEntry:
    if name not in _REGISTRY:
        raise ValueError(f"policy must be one of {list(_REGISTRY)} (optionally NAME:ARGUMENT), got {name!r}")
    return _REGISTRY[name]


def parse_spec(spec: str) -> tuple[PolicyEntry, str | None]:
    """Split and check a spec, without building anything: (entry, argument)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"policy must be a non-empty string NAME or NAME:ARGUMENT, got {spec!r}")
    name, sep, arg = spec.strip().partition(":")
    entry = policy_entry(name)
    if entry.argument is None and sep:
        raise ValueError(f"policy {name!r} takes no argument, got {spec!r}")
    if entry.argument is not None and not arg:
        raise ValueError(f"policy {name!r} needs an argument: {name}:{entry.argument.upper().replace(' ', '_')}")
    return entry, (arg if sep else None)


def check_policy_spec(spec: str, sim: str = "sim2") -> str:
    """Validate ``spec`` for ``sim`` (raises ValueError naming what is wrong); returns it stripped."""
    entry, _ = parse_spec(spec)
    if sim not in entry.sims:
        raise ValueError(f"policy {entry.name!r} runs in {' or '.join(entry.sims)} only, not {sim!r}")
    return spec.strip()


def one_inference_thread() -> None:
    """Put torch (if a learned policy has loaded it) on one intra-op thread.

    A control step of a learned policy is a few small matrix products: on one
    thread it takes 0.2 ms, on two threads of a 2-core machine that also runs
    two training jobs 27 ms (measured; the threads spin against each other).
    The command line and the experiments call this after building their policies;
    a library user who wants other settings calls ``torch.set_num_threads`` after."""
    import sys
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def make_policy(spec: str, sim: str = "sim2") -> Policy:
    """The policy a spec names, for an env of ``sim`` ("sim1" or "sim2")."""
    entry, arg = parse_spec(check_policy_spec(spec, sim))
    return entry.build(arg, sim)


# ------------------------------------------------------------- built-ins
def _pursuit(arg, sim):
    from fisher.experts.pursuit import PursuitPolicy
    return PursuitPolicy()


def _apf(arg, sim):
    # APF plans for particles; in sim2 the Fossen AUVs fly its plan through the sim2sim tracker.
    from fisher.experts.apf import APFPolicy
    if sim == "sim1":
        return APFPolicy()
    from fisher.experts.sim2sim import Sim2SimPolicy
    return Sim2SimPolicy(APFPolicy())


def _apf_feedback(arg, sim):
    from fisher.experts.apf_feedback import APFFeedbackPolicy
    return APFFeedbackPolicy()


def _apf_rl(arg, sim):
    # The paper's RL sim2sim tracker (the shipped one) in place of the LQR tracker.
    from fisher.experts.apf import APFPolicy
    from fisher.experts.sim2sim import Sim2SimPolicy
    from fisher.learn.rl_tracker import pretrained_tracker
    return Sim2SimPolicy(APFPolicy(), tracker=pretrained_tracker(), name="apf-rl")


def _mpc(arg, sim):
    from fisher.experts.mpc import MPCPolicy
    return MPCPolicy()


def _pretrained(algorithm: str):
    """``ALGO:pretrained``: the shipped weights (refused where none ship, or where a folder of that
    name here makes the spec ambiguous: ``ALGO:./pretrained`` names the folder)."""
    from fisher.learn.pretrained import PretrainedPolicy, available_pretrained
    if Path("pretrained").exists():
        raise ValueError(f"{algorithm}:pretrained: 'pretrained' is both the shipped weights and a path here; "
                         f"write {algorithm}:./pretrained for the path")
    shipped = sorted({a for a, _, _ in available_pretrained()})
    if algorithm not in shipped:
        raise ValueError(f"{algorithm}:pretrained: no {algorithm} weights ship with fisher (pretrained: "
                         f"{', '.join(shipped)})")
    return PretrainedPolicy(algorithm)


def _learned(algorithm: str):
    def build(arg, sim):
        if arg == "pretrained":
            return _pretrained(algorithm)
        from fisher.learn.policy import load_policy
        policy = load_policy(arg, name=f"{algorithm}:{arg}")
        if policy.meta["algorithm"] != algorithm:
            raise ValueError(f"{arg}: a {policy.meta['algorithm']} policy, not {algorithm}")
        return policy
    return build


def _transformer(algorithm: str):
    """MAIGDT (conditioned on the demonstration its file carries) or DT (at its stored target return)."""
    def build(arg, sim):
        if arg == "pretrained":
            return _pretrained(algorithm)
        if algorithm == "maigdt":
            from fisher.learn.maigdt import load_maigdt_policy
            return load_maigdt_policy(arg, name=f"maigdt:{arg}")
        from fisher.learn.dt import load_dt_policy
        return load_dt_policy(arg, name=f"dt:{arg}")
    return build


def _cbf(arg, sim):
    # Any other spec, its actions through the CBF safety filter (not in the paper).
    from fisher.experts.safety import SafetyFilter
    if arg.partition(":")[0] == "cbf":
        raise ValueError(f"cbf:{arg}: the filter is applied once; give cbf:POLICY with POLICY not itself cbf")
    return SafetyFilter(make_policy(arg, sim))


register_policy(PolicyEntry("pursuit", _pursuit, ("sim1", "sim2"), None,
                            "pure pursuit of a slot beside the target; knows nothing of obstacles"))
register_policy(PolicyEntry("apf", _apf, ("sim1", "sim2"), None,
                            "artificial potential field expert (sim2: flown through the sim2sim tracker)"))
register_policy(PolicyEntry("apf-feedback", _apf_feedback, ("sim2",), None,
                            "the APF's field computed afresh on the true state each step, through the LQR tracker "
                            "(a DAgger labeller; not in the paper)"))
register_policy(PolicyEntry("apf-rl", _apf_rl, ("sim2",), None,
                            "APF expert flown through the RL sim2sim tracker (SAC) instead of the LQR one"))
register_policy(PolicyEntry("mpc", _mpc, ("sim2",), None,
                            "CasADi model predictive control on the Fossen model"))
register_policy(PolicyEntry("madac", _learned("madac"), ("sim2",), "run",
                            "MADAC actors from a training run folder (or policy file), or 'pretrained'"))
register_policy(PolicyEntry("maidac", _learned("maidac"), ("sim2",), "run",
                            "MAIDAC (decentralised discriminators) actors from a training run folder"))
register_policy(PolicyEntry("gail-ppo", _learned("gail-ppo"), ("sim2",), "run",
                            "GAIL+PPO actors from a training run folder"))
register_policy(PolicyEntry("sac-ctde", _learned("sac-ctde"), ("sim2",), "run",
                            "SAC+CTDE actors (trained on the env's reward) from a training run folder"))
register_policy(PolicyEntry("cql", _learned("cql"), ("sim2",), "run",
                            "CQL actors (offline, on a dataset's env reward) from a training run folder"))
register_policy(PolicyEntry("maigdt", _transformer("maigdt"), ("sim2",), "run",
                            "MAIGDT (offline) from a training run folder, conditioned on the demonstration it carries, "
                            "or 'pretrained'"))
register_policy(PolicyEntry("dt", _transformer("dt"), ("sim2",), "run",
                            "Decision Transformer (offline) from a training run folder, at its stored target return"))
register_policy(PolicyEntry("cbf", _cbf, ("sim2",), "policy",
                            "another policy's actions through a control-barrier-function safety filter that keeps "
                            "each AUV 8.5 m from every obstacle's surface (not in the paper), e.g. cbf:maigdt:RUN"))
