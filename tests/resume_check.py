"""What the resume tests of the learners share: cut a run right after its first checkpoint, then resume it."""
import numpy as np
import pytest


def comparable(rows):
    """Log rows without wall-clock times, NaN (a loss the algorithm has not) as None so that it compares equal."""
    return [{k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in r.items() if k != "wall_s"}
            for r in rows]


def assert_same_arrays(a, b):
    """Two checkpoints' arrays (name -> array) hold the same names and bit-identical values."""
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def interrupted_then_resumed(monkeypatch, loop_module, start, resume, at_cut=None):
    """Call ``start()`` until ``loop_module.save_checkpoint`` has written its first checkpoint, as if Ctrl-C
    hit right then; call ``at_cut()`` (checks on the cut folder), then ``resume()`` and return what it returns
    (the resumed run's log rows)."""
    real_save, calls = loop_module.save_checkpoint, []

    def save_then_interrupt(*args, **kwargs):
        real_save(*args, **kwargs)
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(loop_module, "save_checkpoint", save_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        start()
    monkeypatch.setattr(loop_module, "save_checkpoint", real_save)
    assert len(calls) == 1
    if at_cut is not None:
        at_cut()
    return resume()
