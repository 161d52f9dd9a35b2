"""Datasets of episodes: one recorder, one loader, for expert demonstrations and learned rollouts alike.

A dataset is a list of episodes recorded as the MDP of Section III plus the
full world state.  Each episode is an :class:`~fisher.sim.record.EpisodeRecord`
(world state, applied actions, raw reward terms, termination) whose extras
hold every AUV's observation at every state (``observations``, (T+1, N, D)
float32) and the rewards of all three settings (``rewards_all_settings``,
(T, 3, N), in the order of :data:`REWARD_SETTINGS`).

File format, ``dataset_schema_version`` 1: one ``.npz`` archive, no pickle::

    dataset_schema_version   0-d int64, = 1
    metadata                 0-d str, JSON: scenario, n_agents, sim, expert, seeds,
                             n_episodes, obs_dim, dt_s, randomize, reward_settings,
                             software_version, created_utc
    ep00000__<key> ...       episode 0 in the EpisodeRecord file schema
                             (schema_version, t_s, auv_state, ..., extra__observations, ...)
    ep00001__<key> ...       episode 1, and so on

Written atomically (temporary name, then rename); :func:`record_dataset`
rewrites the file after every finished episode, so an interrupted recording
leaves a valid dataset of the episodes done.  :func:`load_dataset` checks the
version, the metadata (fields and types), every episode's record schema (at
least one step), the observation shapes and that the stored rewards (the
record's own setting and all three) equal the ones the reward module
computes from the stored terms; it says what is wrong with a bad file.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from fisher.data.rollout import rollout
from fisher.sim.record import EpisodeRecord, atomic_write, read_npz
from fisher.sim.names import REWARD_SETTINGS, SIMS
from fisher.sim.reward import reward_from_terms

DATASET_SCHEMA_VERSION = 1
_EP = re.compile(r"^ep(\d{5})__(.+)$")

def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


# Metadata field -> (check, what is allowed).
_META_CHECKS = {
    "scenario": (lambda v: isinstance(v, str) and v != "", "a non-empty string"),
    "n_agents": (lambda v: _is_int(v) and v >= 2, "an integer >= 2"),
    "sim": (lambda v: v in SIMS, f"one of {list(SIMS)}"),
    "expert": (lambda v: isinstance(v, str), "a string"),
    "seeds": (lambda v: isinstance(v, list) and all(_is_int(x) for x in v), "a list of integers"),
    "n_episodes": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "obs_dim": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "dt_s": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < float("inf"),
             "a number > 0"),
    "randomize": (lambda v: isinstance(v, bool), "true or false"),
    "reward_settings": (lambda v: v == list(REWARD_SETTINGS), f"{list(REWARD_SETTINGS)}"),
    "software_version": (lambda v: isinstance(v, str), "a string"),
}


def all_setting_rewards(record: EpisodeRecord) -> np.ndarray:
    """Rewards (T, 3, N) of every setting from the record's raw terms."""
    return np.stack([reward_from_terms(record.reward_terms, s, record.n_agents) for s in REWARD_SETTINGS], axis=1)


@dataclass
class Dataset:
    """Episodes plus metadata, as loaded from (or about to be written to) a file."""

    episodes: list[EpisodeRecord]
    metadata: dict

    def transitions(self, setting: str = "cooperative") -> dict[str, np.ndarray]:
        """All episodes as flat per-step arrays for learners (M = total steps):
        obs and next_obs (M, N, D), actions (M, N, 2), rewards (M, N) of ``setting``,
        terminated (M,) (true only on an episode's final, terminal transition:
        the transition into an absorbing state), truncated (M,), episode (M,)."""
        if setting not in REWARD_SETTINGS:
            raise ValueError(f"setting must be one of {REWARD_SETTINGS}, got {setting!r}")
        k = REWARD_SETTINGS.index(setting)
        cols = {name: [] for name in ("obs", "next_obs", "actions", "rewards", "terminated", "truncated", "episode")}
        for e, rec in enumerate(self.episodes):
            T = rec.n_steps
            o = rec.extras["observations"]
            last = np.zeros(T, dtype=bool)
            last[-1] = True
            cols["obs"].append(o[:-1])
            cols["next_obs"].append(o[1:])
            cols["actions"].append(rec.actions)
            cols["rewards"].append(rec.extras["rewards_all_settings"][:, k])
            cols["terminated"].append(last & rec.terminated)
            cols["truncated"].append(last & rec.truncated)
            cols["episode"].append(np.full(T, e))
        return {name: np.concatenate(v) for name, v in cols.items()}


def make_dataset(records: list[EpisodeRecord], *, scenario: str, expert: str, randomize: bool) -> Dataset:
    """Wrap recorded episodes (rollouts with ``record_observations=True``) as a Dataset."""
    from fisher import __version__
    if not records:
        raise ValueError("records must hold at least one episode")
    first = records[0]
    for r in records:
        if "observations" not in r.extras:
            raise ValueError("every record needs extras['observations']: use rollout(..., record_observations=True)")
        if r.n_steps < 1:
            raise ValueError(f"record of seed {r.seed}: 0 steps; a dataset episode needs at least one transition")
        # What load_dataset checks against the metadata, refused here rather than written.
        same = (r.n_agents, r.sim, r.dt_s, r.extras["observations"].shape[-1])
        if same != (first.n_agents, first.sim, first.dt_s, first.extras["observations"].shape[-1]):
            raise ValueError("all records of a dataset must have the same n_agents, sim, dt_s and observation size")
        if "rewards_all_settings" not in r.extras:
            r.extras["rewards_all_settings"] = all_setting_rewards(r)
    meta = dict(scenario=scenario, n_agents=first.n_agents, sim=first.sim, expert=expert,
                seeds=[int(r.seed) for r in records], n_episodes=len(records),
                obs_dim=int(first.extras["observations"].shape[-1]), dt_s=first.dt_s, randomize=bool(randomize),
                reward_settings=list(REWARD_SETTINGS), software_version=__version__,
                created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    return Dataset(list(records), meta)


def save_dataset(dataset: Dataset, path) -> Path:
    """Write ``dataset`` to ``path`` (.npz), atomically.  The parent folder must exist."""
    arrays = {"dataset_schema_version": np.array(DATASET_SCHEMA_VERSION, dtype=np.int64),
              "metadata": np.array(json.dumps(dataset.metadata), dtype=np.str_)}
    for e, rec in enumerate(dataset.episodes):
        for key, value in rec.to_arrays().items():
            arrays[f"ep{e:05d}__{key}"] = value
    with atomic_write(path) as f:
        np.savez_compressed(f, **arrays)
    return Path(path)


def load_dataset(path) -> Dataset:
    """Read and check a dataset written by :func:`save_dataset` (never unpickles)."""
    path = Path(path)
    raw = read_npz(path, "demonstration dataset")

    def fail(what: str) -> ValueError:
        return ValueError(f"{path}: {what}")

    v = raw.get("dataset_schema_version")
    if v is None:
        raise fail("key 'dataset_schema_version' missing; not a fisher demonstration dataset")
    if v.shape != () or v.dtype.kind not in "iu" or int(v) != DATASET_SCHEMA_VERSION:
        raise fail(f"key 'dataset_schema_version': expected {DATASET_SCHEMA_VERSION}, got {v!r}")
    m = raw.get("metadata")
    if m is None or m.shape != () or m.dtype.kind != "U":
        raise fail("key 'metadata': missing or not a JSON string")
    try:
        meta = json.loads(str(m))
    except json.JSONDecodeError as e:
        raise fail(f"key 'metadata': not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise fail(f"key 'metadata': expected a JSON object, got {type(meta).__name__}")
    missing = [k for k in _META_CHECKS if k not in meta]
    if missing:
        raise fail(f"key 'metadata': missing fields {missing}")
    for key, (ok, allowed) in _META_CHECKS.items():
        if not ok(meta[key]):
            raise fail(f"metadata field {key!r} must be {allowed}, got {meta[key]!r}")
    if len(meta["seeds"]) != meta["n_episodes"]:
        raise fail(f"metadata field 'seeds' must hold n_episodes = {meta['n_episodes']} seeds, "
                   f"got {len(meta['seeds'])}")

    groups: dict[int, dict[str, np.ndarray]] = {}
    for key, value in raw.items():
        if key in ("dataset_schema_version", "metadata"):
            continue
        hit = _EP.match(key)
        if not hit:
            raise fail(f"unexpected key {key!r} (episodes are stored as epNNNNN__<field>)")
        groups.setdefault(int(hit.group(1)), {})[hit.group(2)] = value
    if sorted(groups) != list(range(meta["n_episodes"])):
        raise fail(f"metadata says {meta['n_episodes']} episodes, the file holds episodes {sorted(groups)}")

    episodes = []
    for e in range(meta["n_episodes"]):
        rec = EpisodeRecord.from_arrays(groups[e], f"{path} (episode {e})")
        if rec.n_steps < 1:
            raise fail(f"episode {e}: has 0 steps; a dataset episode needs at least one transition")
        if (rec.n_agents, rec.sim, rec.seed) != (meta["n_agents"], meta["sim"], meta["seeds"][e]):
            raise fail(f"episode {e}: n_agents, sim, seed = {rec.n_agents}, {rec.sim!r}, {rec.seed} disagree with "
                       f"the metadata ({meta['n_agents']}, {meta['sim']!r}, {meta['seeds'][e]})")
        if not np.isclose(rec.dt_s, meta["dt_s"], rtol=0, atol=1e-12):
            raise fail(f"episode {e}: dt_s = {rec.dt_s} disagrees with the metadata's {meta['dt_s']}")
        if not np.allclose(rec.rewards, reward_from_terms(rec.reward_terms, rec.reward_setting, rec.n_agents),
                           atol=1e-9):
            raise fail(f"episode {e}: 'rewards' disagree with the stored reward terms "
                       f"(setting {rec.reward_setting!r})")
        obs = rec.extras.get("observations")
        expect = (rec.n_steps + 1, meta["n_agents"], meta["obs_dim"])
        if obs is None or obs.dtype.kind != "f" or obs.shape != expect or not np.all(np.isfinite(obs)):
            got = None if obs is None else f"{obs.shape} of {obs.dtype}"
            raise fail(f"episode {e}: extra 'observations' must be finite floats of shape {expect}, got {got}")
        stored = rec.extras.get("rewards_all_settings")
        if stored is None or stored.shape != (rec.n_steps, 3, rec.n_agents):
            raise fail(f"episode {e}: extra 'rewards_all_settings' missing or of the wrong shape")
        if not np.allclose(stored, all_setting_rewards(rec), atol=1e-9):
            raise fail(f"episode {e}: 'rewards_all_settings' disagree with the stored reward terms")
        episodes.append(rec)
    return Dataset(episodes, meta)


# Metadata fields that say when and by which release a file was written, not what it holds.
_STAMPS = ("created_utc", "software_version")
# Each episode's controller name: a label that may hold where its policy was loaded from (a run
# folder's absolute path); the metadata's ``expert`` names the source.
_NAMES = re.compile(r"^ep\d{5}__controller$")


def dataset_digest(path) -> str:
    """SHA-256 (hex) of what the dataset file at ``path`` holds: every array (name, dtype, shape,
    bytes) but the episodes' controller names, and the metadata less its stamps (``created_utc``,
    ``software_version``).  The same episodes recorded again, in another session or another
    experiment folder, give the same digest; the file's own bytes do not, since the metadata carries
    the recording time.  ValueError for a file that is no dataset."""
    raw = read_npz(Path(path), "demonstration dataset")
    if "dataset_schema_version" not in raw:
        raise ValueError(f"{path}: key 'dataset_schema_version' missing; not a fisher dataset")
    if "metadata" not in raw or raw["metadata"].shape != () or raw["metadata"].dtype.kind != "U":
        raise ValueError(f"{path}: key 'metadata' missing or not a JSON string; not a fisher dataset")
    try:
        meta = json.loads(str(raw["metadata"]))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: key 'metadata': not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: key 'metadata': expected a JSON object, got {type(meta).__name__}")
    h = hashlib.sha256(json.dumps({k: v for k, v in meta.items() if k not in _STAMPS}, sort_keys=True).encode())
    for key in sorted(k for k in raw if k != "metadata" and not _NAMES.match(k)):
        a = raw[key]
        h.update(f"\0{key}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def check_fits(dataset: Dataset, n_agents: int, obs_dim: int, sim: str = "sim2", what: str = "dataset") -> None:
    """ValueError unless the dataset's episodes have ``n_agents`` AUVs, observations of size
    ``obs_dim`` and come from ``sim`` (what a learner or an env of that shape can use);
    ``what`` names the dataset in the message."""
    m = dataset.metadata
    if m["n_agents"] != n_agents or m["obs_dim"] != obs_dim or m["sim"] != sim:
        raise ValueError(f"{what}: {m['n_agents']} AUVs, observation size {m['obs_dim']}, {m['sim']}; "
                         f"needed: {n_agents} AUVs, size {obs_dim}, {sim}")


def check_held_out(dataset: Dataset, scenario: str, seeds, what: str = "dataset") -> None:
    """ValueError if an episode of ``dataset`` in ``scenario`` was recorded on one of the evaluation
    ``seeds``: a seed fixes the layout, so a learner would be evaluated on layouts it trained on."""
    if dataset.metadata["scenario"] != scenario:  # names as recorded: other layouts entirely
        return
    held = {int(s) for s in seeds}
    hits = sorted({int(rec.seed) for rec in dataset.episodes} & held)
    if hits:
        raise ValueError(f"{what}: episodes recorded on evaluation seeds {hits[:5]}{' ...' if len(hits) > 5 else ''} "
                         f"(the run evaluates on seeds {min(held)}..{max(held)}); record it on other seeds")


def record_dataset(env, policy, seeds, *, scenario: str, expert: str, randomize: bool,
                   path=None, progress: bool = True, check=None, labels: str | None = None) -> Dataset:
    """Roll ``policy`` out once per seed in ``env`` and collect a Dataset.

    The same recorder serves the experts (APF through sim2sim, MPC) and learned
    policies.  With ``path``, the dataset of the episodes finished so far is
    written there (atomically) after each episode, so an interrupt or a crash
    leaves a valid, loadable file (or none, before the first episode ends).
    ``check(record)``, if given, sees each episode before it is kept: what it
    raises stops the recording with that episode left out (e.g. a diverged
    simulation, which is no demonstration).  ``labels``: the key of a (T, N, 2) array the
    policy reports in its episode extras that is recorded as the episode's actions in place of
    the applied ones, which move to ``extras["applied_action"]`` (DART demonstrations,
    :class:`fisher.experts.dart.NoisyExpert`: each visited state labelled with the expert's
    clean action).
    """
    records, dataset = [], None
    for seed in tqdm(list(seeds), desc=f"{expert} episodes", disable=not progress):
        rec = rollout(env, policy, seed=int(seed), record_observations=True)
        if check is not None:
            check(rec)
        if labels is not None:
            rec = relabelled(rec, labels)
        records.append(rec)
        dataset = make_dataset(records, scenario=scenario, expert=expert, randomize=randomize)
        if path is not None:
            save_dataset(dataset, path)
    if dataset is None:
        raise ValueError("seeds must hold at least one seed")
    return dataset


def relabelled(record: EpisodeRecord, key: str) -> EpisodeRecord:
    """A copy of ``record`` whose actions are ``record.extras[key]`` (T, N, 2) and whose applied
    actions are kept as ``extras["applied_action"]``; ValueError if the extras lack the key or
    its array has another shape."""
    if key not in record.extras:
        raise ValueError(f"labels: the episode's extras hold no {key!r} (they hold {sorted(record.extras)})")
    new = np.asarray(record.extras[key], dtype=float)
    if new.shape != record.actions.shape:
        raise ValueError(f"labels: extras[{key!r}] has shape {new.shape}, the actions {record.actions.shape}")
    extras = {k: v for k, v in record.extras.items() if k != key}
    extras["applied_action"] = record.actions
    return replace(record, actions=new, extras=extras)


def holds_episodes(path, episodes: int, *, seeds=None, scenario: str | None = None, n_agents: int | None = None,
                   expert: str | None = None) -> bool:
    """Whether the dataset file ``path`` exists and holds ``episodes`` episodes (and, where given,
    exactly these ``seeds`` of this ``scenario``, N and ``expert``): a recording an experiment can
    keep.  :func:`record_dataset` rewrites its file after every episode, so a shorter file is an
    interrupted recording, and a file of other seeds or another source another recording: both
    are to be made again."""
    return complete_dataset(path, episodes, seeds=seeds, scenario=scenario, n_agents=n_agents,
                            expert=expert) is not None


def dataset_expert(path) -> str | None:
    """The ``expert`` a dataset file was recorded with (only its metadata is read), or None where
    there is no file.  ValueError if the file has no readable metadata."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as raw:
            meta = json.loads(str(raw["metadata"][()]))
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"{path}: not a dataset file with readable metadata ({e})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("expert"), str):
        raise ValueError(f"{path}: metadata without an 'expert' string")
    return meta["expert"]


def complete_dataset(path, episodes: int, *, seeds=None, scenario: str | None = None, n_agents: int | None = None,
                     expert: str | None = None) -> "Dataset | None":
    """The dataset in ``path`` where it is one :func:`holds_episodes` keeps, else None (read once)."""
    path = Path(path)
    if not path.is_file():
        return None
    ds = load_dataset(path)
    wanted = {"n_episodes": episodes, "seeds": None if seeds is None else [int(s) for s in seeds],
              "scenario": scenario, "n_agents": n_agents, "expert": expert}
    return ds if all(v is None or ds.metadata[k] == v for k, v in wanted.items()) else None
