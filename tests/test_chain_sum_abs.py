"""sum-abs on long chains (n >= 4, the compiled Newton-KKT solver; issue 9).

The path of sum-abs stops early and hands over to the exact finish (``_chain_ik``,
HANDOVER_STAGE). Every answer is checked here against facts computed independently of the
solver:

- the end-point (``kinematics.endpoint``, not the solver's chain), the joint limits;
- the subgradient (KKT) conditions of ``min sum |q_i - q0_i|  s.t.  p(q) = T``, ``|q_i| <=
  qmax_i`` with a Jacobian from central finite differences of the end-point and
  multipliers by least squares on the moved joints: ``(J^T mu)_i = sign(d_i)`` where
  ``d_i != 0``, ``|(J^T mu)_i| <= 1`` where ``d_i = 0``, the limit's sign at a limit;
- local minimality by brute force: feasible configurations sampled around the answer (the
  first n - 2 angles perturbed, the last two from the two-link closed form, eq. 7) never
  have a smaller objective;
- on n = 4 a dense scan of the two free angles with eq. 7 for the last two (every grid point
  an exact solution of p(q) = T) finds no configuration better than the answer.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import complete_by_closed_form as complete
from helpers import far_targets, fd_jacobian, q0_for

from dualtriangle import kinematics as kin
from dualtriangle import presets
from dualtriangle import redundancy as rd


def subgradient_violation(arm, q, q0):
    """Largest violation of the first-order conditions of sum-abs at q: moved joints
    ``m_i = sign(d_i)``, unmoved ``|m_i| <= 1``, at a limit (LIMIT_MARGIN inside it) the
    multiplier of the limit ``side (m_i - sign(d_i)) >= 0``, with ``m = J^T mu``."""
    d = q - q0
    J = fd_jacobian(arm, q)
    at_lim = arm.joint_limits - np.abs(q) < 10 * rd.LIMIT_MARGIN
    zero = (d == 0.0) & ~at_lim  # the finish puts an unmoved joint exactly at q0
    moved = ~zero & ~at_lim
    sg = np.sign(d)
    mu = np.linalg.lstsq(J[:, moved].T, sg[moved], rcond=None)[0]
    m = J.T @ mu
    viol = [np.abs(m[moved] - sg[moved]).max()]
    viol += list(np.abs(m[zero]) - 1.0)
    viol += list(np.sign(q[at_lim]) * (sg[at_lim] - m[at_lim]))
    return max(viol)


def sum_abs(q, q0):
    return np.abs(np.asarray(q) - q0).sum(-1)


@pytest.mark.parametrize("n", [10, 30])
def test_far_targets_certified_first_order_and_locally_minimal(n):
    arm = presets.paper_arm(n)
    q0 = q0_for(n)
    T = far_targets(arm, q0, 6, seed=100 + n)
    res = rd.ik(arm, T, q0, "sum-abs")
    assert np.all(res.success)
    q = np.atleast_2d(res.q)
    err = np.linalg.norm(kin.endpoint(arm, q) - T, axis=1)
    assert np.max(err) <= 1e-12 * arm.length_scale
    rng = np.random.default_rng(n)
    for i in range(len(T)):
        qi = q[i]
        assert subgradient_violation(arm, qi, q0) <= 1e-6
        f = sum_abs(qi, q0)
        assert res.objective_value[i] == f
        # feasible neighbours: the first n - 2 angles moved by up to r, eq. 7 for the rest
        # (the elbow that reproduces the answer itself)
        ((qa, _oka), (qb, _okb)) = complete(arm, T[i], qi[None, : n - 2])
        elbow = 0 if np.max(np.abs(qa[0] - qi)) < np.max(np.abs(qb[0] - qi)) else 1
        for r in (1e-6, 1e-4, 1e-2):
            head = qi[: n - 2] + r * rng.uniform(-1.0, 1.0, (400, n - 2))
            # moves of single joints too: the kink of |d| is where a neighbour can win
            for j in range(n - 2):
                e = np.zeros((2, n - 2))
                e[0, j] = r
                e[1, j] = -r
                head = np.r_[head, qi[: n - 2] + e]
            qs, ok = complete(arm, T[i], head)[elbow]
            # the problem's bounds: LIMIT_MARGIN inside the limits
            ok &= np.all(np.abs(qs) <= arm.joint_limits - rd.LIMIT_MARGIN, axis=1)
            assert ok.sum() > 0
            assert np.min(sum_abs(qs[ok], q0)) >= f - 1e-12 * (1 + f)


def test_n4_no_configuration_of_a_dense_scan_is_better():
    arm = presets.paper_arm(4)
    q0 = q0_for(4)
    T = far_targets(arm, q0, 8, seed=7)
    res = rd.ik(arm, T, q0, "sum-abs")
    assert np.all(res.success)
    lim = arm.joint_limits - rd.LIMIT_MARGIN
    g1 = np.linspace(-lim[0], lim[0], 601)[1:-1]
    g2 = np.linspace(-lim[1], lim[1], 601)[1:-1]
    head = np.stack(np.meshgrid(g1, g2, indexing="ij"), -1).reshape(-1, 2)
    for i in range(len(T)):
        f = res.objective_value[i]
        best = np.inf
        for qs, ok in complete(arm, T[i], head):
            ok &= np.all(np.abs(qs) <= lim, axis=1)
            best = min(best, np.min(sum_abs(qs[ok], q0), initial=np.inf))
        assert best < np.inf
        assert f <= best + 1e-12 * (1 + best)
