"""The generated pilot's QP solver (``csrc/drifter_qp.c``, ``drifter_qpb``) returns DAQP's solutions.

Random strictly convex QPs with variable bounds, rows and equalities are solved by the C solver
(H packed; rows stored densely or by their leading parts, shared ones included; from no start,
from a random working set and from its own answer, then at once) and by
:class:`drifter.controllers.qp.DenseQP` (DAQP) / :func:`~drifter.controllers.qp.solve_qp`: the
same minimizer and multipliers to 1e-9 and 1e-6 (relative; measured 1.5e-10 and 2.4e-10).
Infeasible problems, an iteration limit, bad data, a Hessian that is not positive definite and
more active rows than the workspace holds are failures; the single-precision build solves
well-conditioned problems to 1e-5 (relative; measured 3e-7).
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from drifter.controllers.qp import DenseQP, solve_qp
from drifter.embedded.build import build_shared, compiler, copy_sources, write_config

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler (set $CC or install gcc)")

NMAX, MMAX = 24, 30
SOURCES = ("drifter_common.h", "drifter_qp.h", "drifter_qp.c")
# Flat functions over the workspace for ctypes (the workspace's size is the C compiler's).
SHIM = """#include "drifter_qp.h"
int shim_size(void) { return (int)sizeof(drifter_qpb); }
void shim_init(void *w) { drifter_qpb_init((drifter_qpb *)w); }
int shim_solve(void *w, int n, int m, const drifter_real *H, const drifter_real *f, const drifter_real *A,
               const int *row_start, const int *row_len, const drifter_real *lower, const drifter_real *upper,
               const int *start, drifter_real *z, drifter_real *lam, int *state, int *iterations)
{
    drifter_qpb *q = (drifter_qpb *)w;
    int i, status = drifter_qpb_solve(q, n, m, H, f, m > 0 ? A : 0, row_start, row_len, lower, upper,
                                      start, z);
    for (i = 0; i < n + m; ++i) {
        lam[i] = q->mu[i];
        state[i] = q->state[i];
    }
    *iterations = q->iterations;
    return status;
}
"""
OK, INFEASIBLE, ITERATION_LIMIT, BAD_DATA, NOT_CONVEX, WORKSPACE = range(6)


class CQP:
    """``drifter_qpb`` built with ``constants`` in ``precision``, called through the shim."""

    def __init__(self, directory, precision: str = "double", **constants: float | int) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        write_config(directory / "drifter_config.h",
                     {"DRIFTER_QP_NMAX": NMAX, "DRIFTER_QP_MMAX": MMAX, **constants}, precision)
        copy_sources(SOURCES, directory)
        (directory / "shim.c").write_text(SHIM)
        self.lib = ctypes.CDLL(str(build_shared(directory)))
        self.real = np.float64 if precision == "double" else np.float32
        self.work = ctypes.create_string_buffer(self.lib.shim_size())
        self.lib.shim_init(self.work)

    def solve(self, H, f, A, lower, upper, start=None, rows=None):
        """``(status, z, lam, state, iterations)``; ``A`` None for no rows; ``rows``:
        ``(storage, row_start, row_len)`` for A (either index array may be None, to test the check)."""
        n, m = len(f), (0 if A is None else len(A))
        size = len(H)
        packed = np.concatenate([np.asarray(H)[i, :i + 1] for i in range(size)])
        storage, row_start, row_len = (np.zeros(1) if A is None else A, None, None) if rows is None else rows
        reals = [np.ascontiguousarray(a, dtype=self.real) for a in (packed, f, storage, lower, upper)]
        ints = [None if a is None else np.ascontiguousarray(a, dtype=np.int32)
                for a in (row_start, row_len, start)]
        z, lam = np.zeros(n, self.real), np.zeros(n + m, self.real)
        state, iterations = np.zeros(n + m, np.int32), np.zeros(1, np.int32)

        def ptr(a):
            return None if a is None else a.ctypes.data_as(ctypes.c_void_p)

        args = [*reals[:3], *ints[:2], *reals[3:], ints[2], z, lam, state, iterations]
        status = self.lib.shim_solve(self.work, n, m, *(ptr(a) for a in args))
        return status, z.astype(float), lam.astype(float), state.copy(), int(iterations[0])


@pytest.fixture(scope="module")
def cqp(tmp_path_factory):
    return CQP(tmp_path_factory.mktemp("qp"))


def random_qp(rng, n, m, equalities=0.05, free=0.2):
    """A strictly convex QP with some bounds missing and some equalities; feasible often, not always."""
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    f = 3.0 * rng.normal(size=n)
    A = rng.normal(size=(m, n))
    lower = -np.concatenate([rng.uniform(0, 2, n), rng.uniform(0, 3, m)])
    upper = np.concatenate([rng.uniform(0, 2, n), rng.uniform(0, 3, m)])
    lower[rng.random(n + m) < free] = -np.inf
    upper[rng.random(n + m) < free] = np.inf
    eq = rng.random(n + m) < equalities
    lower[eq] = upper[eq] = rng.uniform(-0.5, 0.5, eq.sum())
    return H, f, A, lower, upper


def test_random_qps_match_daqp_from_any_start(cqp):
    """Bounds, rows and equalities; cold, from a random working set, and from its own answer (then
    at once): DAQP's minimizer and multipliers (its sign: positive at an upper bound)."""
    rng = np.random.default_rng(0)
    solved = worst = worst_lam = 0.0
    for trial in range(300):
        n, m = int(rng.integers(1, NMAX + 1)), int(rng.integers(0, MMAX + 1))
        H, f, A, lower, upper = random_qp(rng, n, m)
        ref = DenseQP(n, warm_start=False).solve(H, f, lower, upper, A)
        start = None if trial % 2 else rng.integers(-1, 2, n + m)
        status, z, lam, state, _ = cqp.solve(H, f, A if m else None, lower, upper, start)
        assert (status == OK) == ref.ok, (trial, status, ref.status)
        if not ref.ok:
            continue
        solved += 1
        worst = max(worst, np.abs(z - ref.z).max() / (1.0 + np.abs(ref.z).max()))
        worst_lam = max(worst_lam, np.abs(lam - ref.duals).max() / (1.0 + np.abs(ref.duals).max()))
        again, z2, _, _, iterations = cqp.solve(H, f, A if m else None, lower, upper, state)
        assert again == OK and iterations == 1
        np.testing.assert_allclose(z2, z, atol=1e-12 * (1.0 + np.abs(z).max()))
    assert solved > 150
    assert worst < 1e-9  # measured 1.5e-10
    assert worst_lam < 1e-6  # measured 2.4e-10


def test_rows_only_qps_match_solve_qp(cqp):
    rng = np.random.default_rng(1)
    for trial in range(100):
        n, m = int(rng.integers(1, NMAX + 1)), int(rng.integers(1, MMAX - NMAX + 1))
        H, f, A, lower, upper = random_qp(rng, n, m, equalities=0.0)
        ref = solve_qp(H, f, A, lower[n:], upper[n:])
        free = np.full(n, np.inf)
        start = None if trial % 2 else rng.integers(-1, 2, n + m)
        status, z, _, _, _ = cqp.solve(H, f, A, np.concatenate([-free, lower[n:]]),
                                       np.concatenate([free, upper[n:]]), start)
        assert ref.ok and status == OK
        np.testing.assert_allclose(z, ref.z, atol=1e-9 * (1.0 + np.abs(ref.z).max()))


def test_rows_by_their_leading_parts_and_shared(cqp):
    """Rows given by start and length (lower triangular, and prefixes of one stored row) solve as dense."""
    rng = np.random.default_rng(5)
    for _ in range(60):
        n = int(rng.integers(2, NMAX + 1))
        k = min(n, MMAX // 2)
        H, f, _, _, _ = random_qp(rng, n, 0)
        lower_tri = np.tril(rng.normal(size=(k, n)), 0)
        shared = rng.normal(size=n)
        A = np.vstack([lower_tri, np.tril(np.ones((k, n)), 0) * shared])
        storage = np.concatenate([lower_tri[i, :i + 1] for i in range(k)] + [shared])
        row_start = [i * (i + 1) // 2 for i in range(k)] + [k * (k + 1) // 2] * k
        row_len = [i + 1 for i in range(k)] * 2
        box = np.full(n, 1.0)
        lower = np.concatenate([-box, rng.uniform(-2, -0.1, 2 * k)])
        upper = np.concatenate([box, rng.uniform(0.1, 2, 2 * k)])
        dense = cqp.solve(H, 5.0 * f, A, lower, upper)
        packed = cqp.solve(H, 5.0 * f, A, lower, upper, rows=(storage, row_start, row_len))
        ref = DenseQP(n, warm_start=False).solve(H, 5.0 * f, lower, upper, A)
        assert ref.ok and dense[0] == packed[0] == OK
        np.testing.assert_allclose(packed[1], ref.z, atol=1e-9 * (1.0 + np.abs(ref.z).max()))
        np.testing.assert_allclose(packed[1], dense[1], atol=1e-12 * (1.0 + np.abs(ref.z).max()))


def test_infeasible_problems_are_detected(cqp):
    rng = np.random.default_rng(2)
    infeasible = 0
    for trial in range(300):
        n, m = int(rng.integers(1, 16)), int(rng.integers(1, MMAX + 1))
        H, f, A, _, _ = random_qp(rng, n, m)
        centre, width = 2.0 * rng.normal(size=n + m), rng.uniform(0.0, 1.0, n + m)
        lower, upper = centre - width, centre + width
        ref = DenseQP(n, warm_start=False).solve(H, f, lower, upper, A)
        start = None if trial % 2 else rng.integers(-1, 2, n + m)
        status, z, _, _, _ = cqp.solve(H, f, A, lower, upper, start)
        assert (status == OK) == ref.ok, (trial, status, ref.status)
        if not ref.ok:
            assert status == INFEASIBLE, (trial, status)
            infeasible += 1
        else:
            np.testing.assert_allclose(z, ref.z, atol=1e-9 * (1.0 + np.abs(ref.z).max()))
    assert infeasible > 200


def test_dependent_constraints(cqp):
    """Repeated rows are solved; repeated equalities are redundant when they agree, infeasible when not."""
    H, f = np.eye(3), np.array([1.0, 2.0, 3.0])
    A = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [1.0, 0.0, 0.0]])
    free = np.full(3, np.inf)
    lower = np.concatenate([-free, [1.0, 1.0, 2.0, -np.inf]])
    upper = np.concatenate([free, [np.inf, np.inf, np.inf, 0.2]])
    ref = DenseQP(3, warm_start=False).solve(H, f, lower, upper, A)
    for start in (None, [0, 0, 0, 1, 1, 1, -1]):
        status, z, _, _, _ = cqp.solve(H, f, A, lower, upper, start)
        assert ref.ok and status == OK
        np.testing.assert_allclose(z, [0.2, 0.9, -0.1], atol=1e-12)
    equal = upper.copy()
    equal[3:6] = lower[3:6]
    status, z, _, _, _ = cqp.solve(H, f, A, lower, equal)
    assert status == OK
    np.testing.assert_allclose(z, [0.2, 0.9, -0.1], atol=1e-12)
    lower[5] = equal[5] = 2.1  # 2 (z0 + z1 + z2) = 2.1 against z0 + z1 + z2 = 1
    assert cqp.solve(H, f, A, lower, equal)[0] == INFEASIBLE


@pytest.mark.parametrize("case", ["nan", "infinite-h", "crossed", "too-big", "too-many-rows",
                                  "infinite-lower", "row-too-long", "row-start-alone", "indefinite"])
def test_bad_data_is_a_failure(cqp, case):
    H, f = np.eye(2), np.array([1.0, -1.0])
    A = np.array([[1.0, 1.0]])
    lower, upper = np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 0.5])
    rows, expected = None, BAD_DATA
    assert cqp.solve(H, f, A, lower, upper)[0] == OK
    if case == "nan":
        f[0] = np.nan
    elif case == "infinite-h":
        H[1, 0] = np.inf
    elif case == "crossed":
        lower[2], upper[2] = 0.5, -0.5
    elif case == "infinite-lower":
        lower[0] = np.inf
    elif case == "row-too-long":
        rows = (np.ones(3), [0], [3])
    elif case == "row-start-alone":
        rows = (np.ones(2), [0], None)
    elif case == "indefinite":
        H[1, 1], expected = -1.0, NOT_CONVEX
    elif case == "too-big":
        H, f = np.eye(NMAX + 1), np.zeros(NMAX + 1)
        lower, upper = np.full(NMAX + 2, -1.0), np.full(NMAX + 2, 1.0)
        A = np.ones((1, NMAX + 1))
    elif case == "too-many-rows":
        A = np.ones((MMAX + 1, 2))
        lower, upper = np.full(MMAX + 3, -1.0), np.full(MMAX + 3, 1.0)
    assert cqp.solve(H, f, A, lower, upper, rows=rows)[0] == expected


def test_an_iteration_limit_is_a_failure(tmp_path):
    rng = np.random.default_rng(3)
    H, f, A, lower, upper = random_qp(rng, 12, 20, equalities=0.0, free=0.0)
    f *= 10.0  # far from the box: many constraints to take in
    ref = DenseQP(12, warm_start=False).solve(H, f, lower, upper, A)
    assert ref.ok
    assert CQP(tmp_path / "a", DRIFTER_QP_ITER_MAX=2).solve(H, f, A, lower, upper)[0] == ITERATION_LIMIT
    # The start's solve counts: no iteration allowed is always a failure.
    H, f = np.eye(2), np.array([1.0, -1.0])
    A, lower, upper = np.array([[1.0, 1.0]]), np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 0.5])
    assert CQP(tmp_path / "b", DRIFTER_QP_ITER_MAX=0).solve(H, f, A, lower, upper)[0] == ITERATION_LIMIT


def test_more_active_rows_than_its_room_fail(tmp_path):
    n = 4
    H, f = np.eye(n), -10.0 * np.ones(n)
    A = np.eye(n)  # rows as bounds: all four active at z = 1
    lower, upper = np.full(2 * n, -np.inf), np.concatenate([np.full(n, np.inf), np.ones(n)])
    assert CQP(tmp_path / "a", DRIFTER_QP_ROWS_MAX=3).solve(H, f, A, lower, upper)[0] == WORKSPACE
    status, z, _, _, _ = CQP(tmp_path / "b", DRIFTER_QP_ROWS_MAX=4).solve(H, f, A, lower, upper)
    assert status == OK
    np.testing.assert_allclose(z, np.ones(n), atol=1e-12)


def test_single_precision_solves_the_same_problems(tmp_path):
    single = CQP(tmp_path, "single")
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(100):
        n, m = int(rng.integers(1, 13)), int(rng.integers(0, 16))
        H, f, A, lower, upper = random_qp(rng, n, m, equalities=0.0)
        H += 2.0 * np.eye(n)  # well conditioned, so float's rounding stays near 1e-7
        ref = DenseQP(n, warm_start=False).solve(H, f, lower, upper, A)
        status, z, _, _, _ = single.solve(H, f, A if m else None, lower, upper)
        if ref.ok and status == OK:
            worst = max(worst, np.abs(z - ref.z).max() / (1.0 + np.abs(ref.z).max()))
        else:
            assert ref.ok == (status == OK)
    assert worst < 1e-5  # measured 3e-7
