"""Trained policies shipped with the package (``fisher/learn/pretrained/*.safetensors``).

File names: ``{algorithm}_s{scenario}_n{N}.safetensors``, each a policy file
(:mod:`fisher.learn.policy`; MAIGDT: :func:`fisher.learn.maigdt.save_maigdt`, carrying
the demonstration it is conditioned on) from a run whose command, seed and log are
in ``fisher/learn/pretrained/README.md``.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from fisher.learn.policy import LearnedPolicy, load_policy


def pretrained_folder() -> Path:
    """The folder of the shipped policy files in the installed package."""
    return Path(str(resources.files("fisher.learn") / "pretrained"))


# Built-in scenarios that are one layout under two names (fisher/sim/scenario_data: the same JSON but
# for name and description): Fig. 10's CW task is scenario 2 as drawn, so scenario 2's files are its files.
SAME_LAYOUT = {"2-cw": "2"}


def pretrained_path(algorithm: str, scenario: str, n_agents: int) -> Path:
    """Where the shipped ``algorithm`` file for ``scenario`` and N would be (``"2-cw"``: scenario 2's)."""
    scenario = SAME_LAYOUT.get(str(scenario), str(scenario))
    return pretrained_folder() / f"{algorithm}_s{scenario}_n{int(n_agents)}.safetensors"


def available_pretrained() -> list[tuple[str, str, int]]:
    """(algorithm, scenario, N) of every shipped policy."""
    out = []
    for f in sorted(pretrained_folder().glob("*_s*_n*.safetensors")):
        algorithm, rest = f.stem.split("_s", 1)
        scenario, n = rest.rsplit("_n", 1)
        out.append((algorithm, scenario, int(n)))
    return out


def pretrained(algorithm: str, scenario: str, n_agents: int) -> LearnedPolicy:
    """The shipped ``algorithm`` policy for ``scenario`` and N AUVs (MAIGDT: conditioned on the
    demonstration its file carries); ValueError listing what exists."""
    path = pretrained_path(algorithm, str(scenario), n_agents)
    if not path.is_file():
        have = ", ".join(f"{a} scenario {s} N={n}" for a, s, n in available_pretrained()) or "none"
        raise ValueError(f"no pretrained {algorithm} policy for scenario {scenario!r} with N = {n_agents}; "
                         f"shipped: {have}")
    if algorithm == "maigdt":
        from fisher.learn.maigdt import load_maigdt_policy
        return load_maigdt_policy(path, name="maigdt:pretrained")
    return load_policy(path, name=f"{algorithm}:pretrained")


class PretrainedPolicy:
    """``madac:pretrained``, ``maigdt:pretrained``: picks the shipped policy for the env's scenario and N
    at each reset."""

    def __init__(self, algorithm: str):
        self.algorithm, self.name, self._policy = algorithm, f"{algorithm}:pretrained", None

    def check_env(self, env) -> None:
        """ValueError unless a shipped policy exists for the env's scenario and N and fits the env."""
        self._for(env).check_env(env)

    def _for(self, env):
        key = (env.scenario.name, env.n_agents)
        if self._policy is None or self._key != key:
            self._policy, self._key = pretrained(self.algorithm, *key), key
        return self._policy

    @property
    def demo(self):
        """(T+1, N, D) the demonstration the chosen shipped MAIGDT is conditioned on; AttributeError before
        ``check_env``/``reset`` has chosen one, or for a policy without a demonstration (MADAC)."""
        if self._policy is None:
            raise AttributeError("demo: no shipped policy chosen yet (check_env(env) or reset(env) first)")
        return self._policy.demo

    def reset(self, env) -> None:
        self._for(env).reset(env)

    def act(self, obs, world=None):
        return self._policy.act(obs, world)
