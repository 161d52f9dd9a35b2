"""Exact linearisation from CasADi's algorithmic Jacobians."""
from __future__ import annotations

from collections import OrderedDict

import casadi as ca
import numpy as np

from fisher.dynamics.discretize import DiscreteModel
from fisher.dynamics.fossen import NC, Model


def _jacobians(fun: ca.Function, nx: int, nu: int):
    x, u, c = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("c", NC)
    y = fun(x, u, c)
    return ca.Function("AB", [x, u, c], [ca.jacobian(y, x), ca.jacobian(y, u)])


# Jacobian Functions of the last few model Functions, keyed by id() and holding the model
# Function itself: while an entry lives its id cannot pass to a new object, and the
# identity check below catches an id reused after eviction.  Bounded, so models built in
# a loop do not pile up.
_CACHE: OrderedDict[int, tuple[ca.Function, ca.Function]] = OrderedDict()
_CACHE_SIZE = 16


def linearize(model: Model | DiscreteModel, x, u, current_xy=(0.0, 0.0)):
    """(A, B) of ``model`` at state x (nx,) and input u (nu,), current (2,) m/s.

    For a continuous :class:`Model` these are df/dx, df/du of x' = f(x, u, c);
    for a :class:`DiscreteModel` dF/dx, dF/du of x+ = F(x, u, c).  Both are
    exact (automatic differentiation), as numpy arrays (nx, nx) and (nx, nu).
    """
    fun = model.F if isinstance(model, DiscreteModel) else model.f
    x = np.asarray(x, float).reshape(-1)
    u = np.asarray(u, float).reshape(-1)
    if x.size != model.nx or u.size != model.nu:
        raise ValueError(f"x must have {model.nx} entries and u {model.nu}; got {x.size}, {u.size}")
    key = id(fun)
    entry = _CACHE.get(key)
    if entry is None or entry[0] is not fun:
        entry = _CACHE[key] = (fun, _jacobians(fun, model.nx, model.nu))
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    _CACHE.move_to_end(key)
    A, B = entry[1](x, u, np.asarray(current_xy, float))
    return np.array(A), np.array(B)
