"""Control variates for the Saltelli estimators: a cheap surrogate with known indices.

A surrogate ``g`` of the model ``f`` (typically a PCE) whose variance ``V_g`` and indices
``S1_g``, ``ST_g`` are known exactly is evaluated on the *same* Saltelli design as ``f``. Each
Saltelli/Jansen sum of ``f`` is corrected by the same sum of ``g`` and the exact value::

    V   = Vhat(f)  - Vhat(g)  + V_g
    V_i = Nhat_i(f) - Nhat_i(g) + V_g S1_g,i        Nhat_i = mean(f_B (f_ABi - f_A))
    T_i = That_i(f) - That_i(g) + V_g ST_g,i        That_i = mean((f_A - f_ABi)^2) / 2
    S1_i = V_i / V,   ST_i = T_i / V

(control variates with coefficient 1; Qian, Peherstorfer, O'Malley, Vesselinov, Guo, "Multifidelity
Monte Carlo estimation of variance and sensitivity indices", SIAM/ASA JUQ 6 (2018) 683). Every
corrected sum has the expectation of the plain one whatever ``g`` is, so the estimate is still an
estimate of ``f``'s indices from ``f``'s runs; ``g`` only changes its variance, which is small
when ``f - g`` is small. The CIs still come from the spread of independent replicates, so a poor
surrogate shows up as a wide interval, not as a wrong one. What the runs then estimate is the
surrogate's error in each index, ``S_f - S_g``: an interval that excludes the surrogate's
value says the surrogate is wrong there.

With ``g = 0`` (variance 0) the estimators are the plain Saltelli 2010 / Jansen ones of
:func:`uq.sobol.analyze_sobol`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["SobolControl", "as_control", "controlled_estimates"]


@dataclass(frozen=True)
class SobolControl:
    """A surrogate with exactly known Sobol' indices, used as a control variate.

    Attributes
    ----------
    predict : callable
        ``predict(x) -> y`` for an array ``x`` of shape (m, d) of physical inputs (the
        problem's column order); returns shape (m,).
    variance : float
        Exact output variance of the surrogate under the problem's inputs (>= 0).
    S1, ST : ndarray, shape (d,)
        Its exact first-order and total indices.
    name : str
        What the surrogate is (recorded in the result).
    names : tuple of str, optional
        Its input names in column order; when given they must be the problem's (a surrogate
        of the same inputs in another order would silently correct the wrong indices).
    """

    predict: Callable[[np.ndarray], np.ndarray]
    variance: float
    S1: np.ndarray
    ST: np.ndarray
    name: str = "control"
    names: tuple[str, ...] | None = None

    def __post_init__(self):
        if not callable(self.predict):
            raise ValueError("control.predict must be callable")
        v = float(self.variance)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"control.variance must be finite and >= 0, got {self.variance!r}")
        s1 = np.asarray(self.S1, dtype=float)
        st = np.asarray(self.ST, dtype=float)
        if s1.ndim != 1 or s1.shape != st.shape or not np.all(np.isfinite(s1 + st)):
            raise ValueError("control.S1 and control.ST must be finite 1-D arrays of one "
                             "length (one value per input)")
        object.__setattr__(self, "variance", v)
        object.__setattr__(self, "S1", s1)
        object.__setattr__(self, "ST", st)


def as_control(control: Any, names: tuple[str, ...]) -> SobolControl | None:
    """``control`` as a :class:`SobolControl` for a problem with inputs ``names`` (None stays
    None).

    Anything with ``predict``, ``variance``, ``S1`` and ``ST`` (a :class:`uq.PCEResult`, whose
    input names are checked too) is accepted; its index arrays must have one value per input.
    """
    if control is None:
        return None
    if not isinstance(control, SobolControl):
        missing = [a for a in ("predict", "variance", "S1", "ST") if not hasattr(control, a)]
        if missing:
            raise ValueError(f"control must be a SobolControl or have {missing}; got "
                             f"{type(control).__name__}")
        name = type(control).__name__
        if hasattr(control, "order"):
            name = f"PCE order {control.order} ({control.n_terms} terms)"
        own = getattr(control, "names", None)
        control = SobolControl(control.predict, control.variance, control.S1, control.ST, name,
                               None if own is None else tuple(own))
    if control.S1.size != len(names):
        raise ValueError(f"control has indices for {control.S1.size} inputs, the problem "
                         f"has {len(names)}")
    if control.names is not None and tuple(control.names) != tuple(names):
        raise ValueError(f"control's inputs {tuple(control.names)} are not the problem's "
                         f"{tuple(names)} (same names in the same order)")
    return control


def _sums(blocks: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(variance, Saltelli 2010 numerators, Jansen numerators) of centred output blocks."""
    y = blocks - blocks.mean()
    a, ab, b = y[:, 0:1], y[:, 1:-1], y[:, -1:]
    var = float(np.var(np.concatenate([a, b])))
    return var, np.mean(b * (ab - a), axis=0), 0.5 * np.mean((a - ab) ** 2, axis=0)


def controlled_estimates(
    f_blocks: np.ndarray, g_blocks: np.ndarray, control: SobolControl
) -> tuple[np.ndarray, np.ndarray]:
    """(S1, ST) of ``f`` from its blocks ``(N, d + 2)`` with the control's blocks beside them.

    Returns zeros when the corrected variance is not positive (a constant model).
    """
    vf, nf, tf = _sums(f_blocks)
    vg, ng, tg = _sums(g_blocks)
    var = vf - vg + control.variance
    d = f_blocks.shape[1] - 2
    if not var > 0:
        return np.zeros(d), np.zeros(d)
    s1 = (nf - ng + control.variance * control.S1) / var
    st = (tf - tg + control.variance * control.ST) / var
    return s1, st
