"""One episode of multi-AUV tracking, as arrays in SI units, and its `.npz` file.

An :class:`EpisodeRecord` is what every simulator writes and what evaluation,
plotting and the demonstration datasets read, for expert and learned
controllers alike.  T is the number of control steps taken, N the number of
AUVs, M the number of obstacles.  States are recorded before the first step and
after every step (T + 1 of them); actions and rewards once per step (T).

File format (``schema_version`` 1): a plain ``np.savez`` archive, no pickle.
Every dataclass field is stored under its own name; strings as 0-d unicode
arrays, flags as 0-d bool, ``seed`` as 0-d int64, ``dt_s`` as 0-d float64; each
``extras[name]`` as ``extra__name``.  Files are written atomically: a reader
never sees half a file, and a failed write leaves any older file in place.
"""
from __future__ import annotations

import contextlib
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Iterator, Mapping

import numpy as np

from fisher.sim.names import REWARD_SETTINGS, SIMS, TERMINAL_REASONS, TERMINATION_REASONS, TRUNCATION_REASONS

SCHEMA_VERSION = 1
EXTRA_PREFIX = "extra__"


# Array fields: name -> shape, in terms of T, N, M.  All float64.
_ARRAY_SHAPES = {
    "t_s": ("T+1",),
    "auv_state": ("T+1", "N", 6),
    "auv_vel_xy": ("T+1", "N", 2),
    "target_pos": ("T+1", 2),
    "target_vel": ("T+1", 2),
    "actions": ("T", "N", 2),
    "rewards": ("T", "N"),
    "reward_terms": ("T", "N", 4),
    "obstacles": ("M", 3),
}
_STR_FIELDS = ("scenario", "sim", "reward_setting", "controller", "termination_reason")
_BOOL_FIELDS = ("terminated", "truncated")
# dtype kinds an extra may have: bool, signed/unsigned int, float, unicode.
# Object arrays are refused because they can only be stored by pickling.
_EXTRA_KINDS = "biufU"


@dataclass(eq=False, repr=False)
class EpisodeRecord:
    """One recorded episode (SI units: m, s, rad, m/s, rad/s).

    Fields
    ------
    dt_s : control period (s), 0.08 at 12.5 Hz.
    scenario : scenario name or file path.
    seed : episode seed, -1 when unseeded.
    sim : "sim1" (particles) or "sim2" (Fossen AUVs).
    reward_setting : "cooperative" | "mixed" | "split"; the setting of ``rewards``.
    controller : e.g. "pursuit", "apf", "mpc", "madac"; "" if unknown.
    t_s : (T+1,) time of each recorded state, t_s[0] = 0, strictly increasing.
    auv_state : (T+1, N, 6) [x_m, y_m, psi_rad, u_mps, v_mps, r_radps];
        u, v are body-frame velocities through the water.
    auv_vel_xy : (T+1, N, 2) world-frame velocity over ground (m/s); differs
        from R(psi) [u, v] by the ocean current in sim2.
    target_pos, target_vel : (T+1, 2) target position (m) and velocity (m/s).
    actions : (T, N, 2) applied (clipped) action [v_des_mps, w_des_radps].
    rewards : (T, N) reward of ``reward_setting``.
    reward_terms : (T, N, 4) raw terms [r_tc, r_ti, r_o, r_l] of Sec. III-D,
        so that any reward setting can be recomputed offline.
    obstacles : (M, 3) [cx_m, cy_m, radius_m]; M may be 0.
    terminated, truncated, termination_reason : how the episode ended; the
        reason is one of TERMINATION_REASONS and must agree with the flags.
    extras : optional per-episode arrays keyed by Python identifiers (e.g.
        "action_clip_count", "solver_failures"); dtype bool/int/float/unicode.
        Their values are not checked for finiteness (NaN may mean "no value").

    Construction copies the arrays (as float64) and validates; call
    :meth:`validate` again after modifying a field in place.
    """

    dt_s: float
    scenario: str
    seed: int
    sim: str
    reward_setting: str
    controller: str
    t_s: np.ndarray
    auv_state: np.ndarray
    auv_vel_xy: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    reward_terms: np.ndarray
    obstacles: np.ndarray
    terminated: bool
    truncated: bool
    termination_reason: str
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # numpy scalars (e.g. from a config array) become plain Python values.
        if isinstance(self.dt_s, (np.floating, np.integer)) and not isinstance(self.dt_s, np.bool_):
            self.dt_s = float(self.dt_s)
        if isinstance(self.seed, np.integer):
            self.seed = int(self.seed)
        for name in _BOOL_FIELDS:
            if isinstance(getattr(self, name), np.bool_):
                setattr(self, name, bool(getattr(self, name)))
        for name in _ARRAY_SHAPES:
            value = getattr(self, name)
            try:
                arr = np.array(value, dtype=np.float64)  # always a copy
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name}: expected a float array, got {type(value).__name__} ({e})") from e
            setattr(self, name, arr)
        # An empty obstacle list, [] or np.zeros(0), means M = 0.
        if self.obstacles.size == 0:
            self.obstacles = self.obstacles.reshape(0, 3)
        if not isinstance(self.extras, Mapping):
            raise ValueError(f"extras: expected a dict of arrays, got {type(self.extras).__name__}")
        extras = {}
        for k, v in self.extras.items():
            try:
                extras[k] = np.array(v)
            except (TypeError, ValueError) as e:  # e.g. ragged lists
                raise ValueError(f"extras[{k!r}]: not convertible to an array ({e})") from e
        self.extras = extras
        self.validate()

    # ------------------------------------------------------------------ sizes
    @property
    def n_agents(self) -> int:
        """N, the number of AUVs."""
        return int(self.auv_state.shape[1])

    @property
    def n_steps(self) -> int:
        """T, the number of control steps taken (states recorded: T + 1)."""
        return int(self.t_s.shape[0]) - 1

    @property
    def n_obstacles(self) -> int:
        """M, the number of obstacles."""
        return int(self.obstacles.shape[0])

    def __repr__(self) -> str:
        return (f"EpisodeRecord(scenario={self.scenario!r}, sim={self.sim!r}, "
                f"controller={self.controller!r}, reward_setting={self.reward_setting!r}, "
                f"seed={self.seed}, N={self.n_agents}, T={self.n_steps}, M={self.n_obstacles}, "
                f"termination_reason={self.termination_reason!r})")

    # ------------------------------------------------------------- validation
    def validate(self) -> None:
        """Raise ValueError, naming the field, if the record is inconsistent."""
        for name in _STR_FIELDS:
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name}: expected str, got {type(getattr(self, name)).__name__}")
        for name in _BOOL_FIELDS:
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name}: expected bool, got {type(getattr(self, name)).__name__}")
        if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"seed: expected int (-1 when unseeded), got {type(self.seed).__name__}")
        if self.seed < -1:
            raise ValueError(f"seed: expected >= -1, got {self.seed}")
        if isinstance(self.dt_s, (bool, np.bool_)) or not isinstance(self.dt_s, (int, float, np.integer, np.floating)):
            raise ValueError(f"dt_s: expected a float, got {type(self.dt_s).__name__}")
        if not (np.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f"dt_s: expected a finite period > 0 s, got {self.dt_s}")
        if self.sim not in SIMS:
            raise ValueError(f"sim: expected one of {SIMS}, got {self.sim!r}")
        if self.reward_setting not in REWARD_SETTINGS:
            raise ValueError(f"reward_setting: expected one of {REWARD_SETTINGS}, got {self.reward_setting!r}")
        self._validate_ending()
        self._validate_arrays()
        self._validate_extras()

    def _validate_ending(self) -> None:
        reason = self.termination_reason
        if reason not in TERMINATION_REASONS:
            raise ValueError(f"termination_reason: expected one of {TERMINATION_REASONS}, got {reason!r}")
        if self.terminated and reason not in TERMINAL_REASONS:
            raise ValueError(f"termination_reason: terminated=True needs one of {TERMINAL_REASONS}, got {reason!r}")
        if not self.terminated and reason in TERMINAL_REASONS:
            raise ValueError(f"termination_reason: {reason!r} needs terminated=True")
        if reason in TRUNCATION_REASONS and not self.truncated:
            raise ValueError(f"termination_reason: {reason!r} needs truncated=True")
        if self.truncated and not self.terminated and reason not in TRUNCATION_REASONS:
            raise ValueError(f"termination_reason: truncated=True needs one of {TRUNCATION_REASONS}, got {reason!r}")

    def _validate_arrays(self) -> None:
        for name in _ARRAY_SHAPES:
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.dtype.kind != "f":
                raise ValueError(f"{name}: expected a float ndarray, got {type(arr).__name__}")
        if self.t_s.ndim != 1 or self.t_s.shape[0] < 1:
            raise ValueError(f"t_s: expected shape (T+1,) with T >= 0, got {self.t_s.shape}")
        if self.auv_state.ndim != 3 or self.auv_state.shape[1] < 1:
            raise ValueError(f"auv_state: expected shape (T+1, N, 6) with N >= 1, got {self.auv_state.shape}")
        sizes = {"T": self.n_steps, "N": self.auv_state.shape[1], "M": self.obstacles.shape[0]}
        for name, pattern in _ARRAY_SHAPES.items():
            expected = tuple(sizes["T"] + 1 if p == "T+1" else sizes.get(p, p) for p in pattern)
            shape = getattr(self, name).shape
            if shape != expected:
                sym = "(" + ", ".join(str(p) for p in pattern) + ")"
                raise ValueError(f"{name}: expected shape {sym} = {expected} "
                                 f"(T={sizes['T']}, N={sizes['N']}, M={sizes['M']}), got {shape}")
            bad = ~np.isfinite(getattr(self, name))
            if bad.any():
                idx = tuple(int(i) for i in np.argwhere(bad)[0])
                raise ValueError(f"{name}: expected finite numbers, found {getattr(self, name)[idx]} at index {idx}")
        if self.t_s[0] != 0.0:
            raise ValueError(f"t_s: expected t_s[0] = 0, got {self.t_s[0]}")
        steps = np.diff(self.t_s)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise ValueError(f"t_s: expected strictly increasing times, but t_s[{k + 1}] = {self.t_s[k + 1]} "
                             f"<= t_s[{k}] = {self.t_s[k]}")
        if np.any(self.obstacles[:, 2] <= 0):
            raise ValueError(f"obstacles: expected radius > 0 in column 2, got {self.obstacles[:, 2].min()}")

    def _validate_extras(self) -> None:
        for name, value in self.extras.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise ValueError(f"extras: name {name!r} is not a Python identifier")
            if not isinstance(value, np.ndarray) or value.dtype.kind not in _EXTRA_KINDS:
                kind = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
                raise ValueError(f"extras[{name!r}]: expected a bool/int/float/unicode array, got {kind}")

    # -------------------------------------------------------------------- I/O
    def save(self, path: str | os.PathLike) -> Path:
        """Validate and write the record to ``path`` (an .npz archive), atomically.

        The file is written under exactly the given name (no ".npz" is added).
        The parent folder must exist: FileNotFoundError otherwise.  Returns the path.
        """
        arrays = self.to_arrays()
        # No allow_pickle=False here: numpy < 2.1 would store it as an array.
        # validate() has refused object arrays, so nothing can be pickled.
        with atomic_write(path) as f:
            np.savez(f, **arrays)
        return Path(path)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The validated record as the named arrays of its file format."""
        self.validate()
        arrays: dict[str, np.ndarray] = {"schema_version": np.array(SCHEMA_VERSION, dtype=np.int64)}
        arrays["dt_s"] = np.array(self.dt_s, dtype=np.float64)
        arrays["seed"] = np.array(self.seed, dtype=np.int64)
        for name in _STR_FIELDS:
            arrays[name] = np.array(getattr(self, name), dtype=np.str_)
        for name in _BOOL_FIELDS:
            arrays[name] = np.array(bool(getattr(self, name)))
        for name in _ARRAY_SHAPES:
            arrays[name] = getattr(self, name)
        for name, value in self.extras.items():
            arrays[EXTRA_PREFIX + name] = value
        return arrays

    @classmethod
    def load(cls, path: str | os.PathLike) -> "EpisodeRecord":
        """Read a record written by :meth:`save`.

        Pickled content is never unpickled (``allow_pickle=False``).  A file that
        is not a readable schema-1 record gives ValueError naming the file and,
        where it applies, the key.  A missing file gives FileNotFoundError.
        """
        path = Path(path)
        return cls.from_arrays(read_npz(path, "EpisodeRecord"), path)

    @classmethod
    def from_arrays(cls, raw: dict[str, np.ndarray], path) -> "EpisodeRecord":
        """Rebuild and check a record from the arrays of its file format; ``path``
        names the source in error messages."""
        def fail(key: str, what: str) -> ValueError:
            return ValueError(f"{path}: key {key!r}: {what}")

        if "schema_version" not in raw:
            raise fail("schema_version", "missing; not an EpisodeRecord file")
        version = raw["schema_version"]
        if version.shape != () or version.dtype.kind not in "iu":
            raise fail("schema_version", f"expected a 0-d int, got dtype {version.dtype}, shape {version.shape}")
        if int(version) != SCHEMA_VERSION:
            raise fail("schema_version", f"unsupported version {int(version)} (this code reads {SCHEMA_VERSION})")

        required = ("dt_s", "seed") + _STR_FIELDS + _BOOL_FIELDS + tuple(_ARRAY_SHAPES)
        for key in required:
            if key not in raw:
                raise fail(key, "missing")
        for key in raw:
            if key not in required and key != "schema_version" and not key.startswith(EXTRA_PREFIX):
                raise fail(key, "unexpected key (not part of schema 1)")

        def scalar(key: str, kinds: str, what: str):
            arr = raw[key]
            if arr.shape != () or arr.dtype.kind not in kinds:
                raise fail(key, f"expected a 0-d {what}, got dtype {arr.dtype}, shape {arr.shape}")
            return arr.item()

        kwargs: dict = {"dt_s": float(scalar("dt_s", "f", "float")), "seed": int(scalar("seed", "iu", "int"))}
        for key in _STR_FIELDS:
            kwargs[key] = str(scalar(key, "U", "unicode string"))
        for key in _BOOL_FIELDS:
            kwargs[key] = bool(scalar(key, "b", "bool"))
        for key in _ARRAY_SHAPES:
            if raw[key].dtype.kind != "f":
                raise fail(key, f"expected a float array, got dtype {raw[key].dtype}")
            kwargs[key] = raw[key]
        kwargs["extras"] = {k[len(EXTRA_PREFIX):]: v for k, v in raw.items() if k.startswith(EXTRA_PREFIX)}
        try:
            return cls(**kwargs)
        except ValueError as e:  # shapes, finiteness, names: the message names the field
            raise ValueError(f"{path}: {e}") from e


class RecordBuilder:
    """Collects an episode step by step and returns an :class:`EpisodeRecord`.

    Call order: ``add_state`` (initial state, t = 0), then for every control
    step ``add_step`` (action applied, reward received) followed by
    ``add_state`` (state reached), then ``finish``.  Inputs are copied, so the
    simulator may reuse its buffers.
    """

    def __init__(self, dt_s: float, scenario: str, seed: int, sim: str, reward_setting: str,
                 controller: str, obstacles) -> None:
        self._meta = dict(dt_s=dt_s, scenario=scenario, seed=seed, sim=sim,
                          reward_setting=reward_setting, controller=controller)
        obs = np.array(obstacles, dtype=np.float64)
        if obs.size == 0:
            obs = obs.reshape(0, 3)
        if obs.ndim != 2 or obs.shape[1] != 3:
            raise ValueError(f"obstacles: expected shape (M, 3) [cx_m, cy_m, radius_m], got {obs.shape}")
        self._obstacles = obs
        self._n: int | None = None
        self._states: dict[str, list[np.ndarray]] = {k: [] for k in ("t_s", "auv_state", "auv_vel_xy",
                                                                     "target_pos", "target_vel")}
        self._steps: dict[str, list[np.ndarray]] = {k: [] for k in ("actions", "rewards", "reward_terms")}
        self._finished = False

    @property
    def n_steps(self) -> int:
        """Steps added so far."""
        return len(self._steps["actions"])

    def _copy(self, name: str, value, shape: tuple) -> np.ndarray:
        arr = np.array(value, dtype=np.float64)
        if arr.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
        return arr

    def add_state(self, auv_state, auv_vel_xy, target_pos, target_vel, t_s: float) -> None:
        """Record a state: auv_state (N, 6), auv_vel_xy (N, 2), target_pos (2,), target_vel (2,), t_s (s)."""
        if self._finished:
            raise RuntimeError("RecordBuilder: finish() was already called")
        if len(self._states["t_s"]) != self.n_steps:
            raise RuntimeError("RecordBuilder: add_state called twice without add_step in between")
        if self._n is None:  # the first state fixes N
            shape = np.shape(auv_state)
            if len(shape) != 2 or shape[1] != 6 or shape[0] < 1:
                raise ValueError(f"auv_state: expected shape (N, 6) with N >= 1, got {shape}")
            self._n = int(shape[0])
        n = self._n
        # Check everything before appending anything, so that a rejected call
        # leaves the builder as it was.
        new = {"auv_state": self._copy("auv_state", auv_state, (n, 6)),
               "auv_vel_xy": self._copy("auv_vel_xy", auv_vel_xy, (n, 2)),
               "target_pos": self._copy("target_pos", target_pos, (2,)),
               "target_vel": self._copy("target_vel", target_vel, (2,)),
               "t_s": self._copy("t_s", t_s, ())}
        for k, v in new.items():
            self._states[k].append(v)

    def add_step(self, action, reward, reward_terms) -> None:
        """Record one control step: action (N, 2), reward (N,), reward_terms (N, 4)."""
        if self._finished:
            raise RuntimeError("RecordBuilder: finish() was already called")
        if len(self._states["t_s"]) != self.n_steps + 1:
            raise RuntimeError("RecordBuilder: add_step needs a preceding add_state (the state the action acts on)")
        n = self._n
        new = {"actions": self._copy("action", action, (n, 2)),
               "rewards": self._copy("reward", reward, (n,)),
               "reward_terms": self._copy("reward_terms", reward_terms, (n, 4))}
        for k, v in new.items():
            self._steps[k].append(v)

    def finish(self, terminated: bool, truncated: bool, reason: str,
               extras: Mapping[str, np.ndarray] | None = None) -> EpisodeRecord:
        """Close the episode and return the validated record (T = steps added)."""
        if len(self._states["t_s"]) != self.n_steps + 1:
            raise RuntimeError("RecordBuilder: finish needs the state after the last step (add_state)")
        n = self._n
        arrays = {k: np.stack(v) for k, v in self._states.items()}
        for k, v in self._steps.items():
            tail = {"actions": (n, 2), "rewards": (n,), "reward_terms": (n, 4)}[k]
            arrays[k] = np.stack(v) if v else np.zeros((0,) + tail)
        record = EpisodeRecord(**self._meta, **arrays, obstacles=self._obstacles,
                               terminated=bool(terminated), truncated=bool(truncated),
                               termination_reason=reason, extras=dict(extras or {}))
        # Only a successful finish closes the builder: after a ValueError (say
        # a wrong reason) the caller can call finish again with corrected arguments.
        self._finished = True
        return record


_ZIP_MAGICS = (b"PK\x03\x04", b"PK\x05\x06")  # a zip member, an empty zip
_NPY_MAGIC = b"\x93NUMPY"


def read_npz(path: Path, what: str) -> dict[str, np.ndarray]:
    """Every array of the .npz archive at ``path``, never unpickling anything.

    A missing file gives FileNotFoundError; a folder, or anything unreadable,
    a ValueError naming the file (and the key), ``what`` saying what was
    expected.  A file that does not even start like a zip archive is "not a
    valid .npz file" (numpy would take it for a pickle and print its hint
    about loading it unsafely).
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise ValueError(f"{path}: is a folder, not a file; expected an .npz archive of an {what}")
        if path.exists() and not path.is_file():
            raise ValueError(f"{path}: not a regular file; expected an .npz archive of an {what}")
        with open(path, "rb") as f:
            head = f.read(6)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what}: no such file: {path}") from None
    except OSError as e:  # e.g. a name too long, no permission
        raise ValueError(f"{path}: cannot be read ({e.strerror or e})") from None
    if head.startswith(_NPY_MAGIC):
        raise ValueError(f"{path}: expected an .npz archive of an {what}, found a single .npy array")
    if not head.startswith(_ZIP_MAGICS):
        why = "the file is empty" if not head else "it does not start like a zip archive"
        raise ValueError(f"{path}: not a valid .npz file ({why}); expected an .npz archive of an {what}")
    # np.load and the zip reader raise many kinds of errors on damaged
    # files (BadZipFile, EOFError, zlib.error, ValueError, ...); all of
    # them mean the same thing to the caller: this is not a valid file.
    try:
        npz = np.load(path, allow_pickle=False)
    except Exception as e:
        raise ValueError(f"{path}: not a valid .npz file ({type(e).__name__}: {e})") from e
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: expected an .npz archive of an {what}, found a single .npy array")
    with npz:
        raw = {}
        for key in npz.files:
            try:
                raw[key] = npz[key]
            except Exception as e:
                why = ("it holds a pickled object array, which is refused, not unpickled"
                       if "pickle" in str(e) else f"{type(e).__name__}: {e}")
                raise ValueError(f"{path}: key {key!r} cannot be read ({why})") from e
    return raw


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, param: str = "path") -> Iterator[IO[bytes]]:
    """Open a binary file that replaces ``path`` only when the block succeeds.

    The data goes to a temporary file in the same folder (so ``os.replace`` is
    an atomic rename on POSIX and Windows); on any error the temporary file is
    removed and an existing ``path`` is left untouched.  The parent folder must
    exist: FileNotFoundError naming the parameter ``param`` otherwise, because
    silently creating folders hides typos in output paths.
    """
    target = Path(path)
    parent = target.parent
    if not parent.is_dir():
        raise FileNotFoundError(f"{param}={str(path)!r}: parent folder {str(parent)!r} does not exist "
                                f"(folders are not created automatically)")
    # os.open with O_EXCL and mode 0o666 gives the permissions a plain open()
    # would (umask applied), unlike tempfile.mkstemp's 0o600.
    while True:
        tmp = parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
