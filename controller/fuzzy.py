"""Fuzzy basis functions of the paper's simulation section, eqs. (55)-(56).

Five rules, five inputs per direction j: a_j = [d_z, e_z, f_z, j_t, j_zt] at the tip, with
Gaussian memberships exp(-(a_i - c_l)^2), centres c_l = -1, 0, 1, 2, 3 (the same for every
input), product inference and normalisation (eq. (56), the paper's eq. (20)).

Because every input uses the same centres, the log of rule l's firing strength is

    sum_i -(a_i - c_l)^2 = -sum_i a_i^2 + 2 c_l S - n c_l^2,     S = sum_i a_i,

and the first term is common to all rules, so it cancels in the normalisation:
eps_l = softmax_l(2 c_l S - n c_l^2). The basis depends on the inputs only through their sum
S. Evaluating it this way (log-sum-exp, shifted by the largest logit) never forms a tiny
product, so it cannot underflow to 0/0 however large the inputs are.
"""
from __future__ import annotations

import numpy as np

#: Rule centres c_l = l - 2, l = 1..5 (eq. (55)).
CENTRES = np.array([-1.0, 0.0, 1.0, 2.0, 3.0])
N_RULES = CENTRES.size
N_INPUTS = 5

_TWO_CENTRES = 2.0 * CENTRES
_CENTRES_SQ = CENTRES**2

# Shifted logits below this are clamped before exp(): exp(-700) ~ 1e-304 is still a normal
# double, so no underflow is raised; the clamped rule's weight is negligible anyway.
_LOGIT_FLOOR = -700.0
# |S| is clamped here before the logits are formed; beyond it every basis is one-hot already.
_SUM_LIMIT = 1e300


def fuzzy_inputs(slope: np.ndarray, vel: np.ndarray, slope_rate: np.ndarray) -> np.ndarray:
    """The (3, 5) inputs a_j = [d_z, e_z, f_z, j_t, j_zt] for j = d, e, f (section IV)."""
    slope = np.asarray(slope, dtype=float)
    a = np.empty((3, N_INPUTS))
    a[:, :3] = slope                 # the three tip slopes, shared by every direction
    a[:, 3] = np.asarray(vel, dtype=float)          # j_t
    a[:, 4] = np.asarray(slope_rate, dtype=float)   # j_zt
    return a


def fuzzy_basis(a: np.ndarray) -> np.ndarray:
    """Normalised firing strengths eps_l(a), eq. (56); shape a.shape[:-1] + (5,).

    ``a`` has the n inputs in its last axis (shape (3, 5) for the three directions).
    """
    a = np.asarray(a, dtype=float)
    if not np.isfinite(a).all():
        raise ValueError(f"fuzzy inputs must be finite, got {a!r}")
    return fuzzy_basis_of_sum(a.sum(axis=-1), a.shape[-1])


def fuzzy_basis_of_sum(total: np.ndarray, n: int = N_INPUTS) -> np.ndarray:
    """eps_l from the input sums S = sum_i a_i (the basis depends on nothing else, see the
    module docstring) of n inputs each; shape total.shape + (5,). The inputs' sums must
    be finite (``fuzzy_basis`` checks its inputs)."""
    # ufuncs rather than np.clip: the same values, without np.clip's Python layers
    s = np.minimum(np.maximum(total, -_SUM_LIMIT), _SUM_LIMIT)[..., None]
    # log prod_i mu_l(a_i) up to the rule-independent term -sum a_i^2, eq. (55)
    logits = _TWO_CENTRES * s - n * _CENTRES_SQ
    shifted = logits - logits.max(axis=-1, keepdims=True)
    weights = np.exp(np.maximum(shifted, _LOGIT_FLOOR))
    return weights / weights.sum(axis=-1, keepdims=True)   # eq. (56)
