/* drifter_qp: the dual active-set method of Goldfarb and Idnani for a small dense QP.
 *
 * Each constraint side is written as n+' z >= b+ (n+ = a, b+ = lower for a lower bound;
 * n+ = -a, b+ = -upper for an upper one). With H = L L', the method keeps J = L^-T Q and
 * an upper triangular R with J'N = [R; 0] for the q active normals N: the first q
 * columns of J span the active constraints (in the metric of H^-1), the rest their null
 * space. Adding a constraint p moves z along J2 J2' n+ (which leaves the active ones
 * met) and the multipliers along -R^-1 J1' n+; when an active multiplier would turn
 * negative first, that constraint is dropped and the step to p goes on. Adding and
 * dropping update J and R by Givens rotations, so nothing is refactored. See the header
 * for the interface. */
#include "drifter_qp.h"

#define NMAX DRIFTER_QP_NMAX
/* A bound at or beyond this is no bound (as in DAQP). */
#define QP_HUGE DR(1e30)
/* A step direction shorter than this fraction of its constraint's norm (in the metric of
   H^-1) is taken as zero: the constraint depends on the active ones. */
#define QP_DEPENDENT (DR(1024.0) * DR_EPS)
/* Beyond the tolerance, a violation must exceed the rounding of a'z and its bound to count. */
#define QP_ROUNDOFF (DR(16.0) * DR_EPS)

/* Constraint states. */
#define QP_FREE 0
#define QP_AT_LOWER 1
#define QP_AT_UPPER (-1)
#define QP_EQUALITY 2

void drifter_qp_init(drifter_qp *w)
{
    int i;
    for (i = 0; i < NMAX * NMAX; ++i) {
        w->J[i] = DR(0.0);
        w->R[i] = DR(0.0);
    }
    for (i = 0; i < NMAX; ++i) {
        w->d[i] = w->step[i] = w->r[i] = w->u[i] = w->x[i] = DR(0.0);
        w->active[i] = -1;
        w->side[i] = 0;
    }
    for (i = 0; i < NMAX + DRIFTER_QP_MMAX; ++i) {
        w->lam[i] = DR(0.0);
        w->state[i] = QP_FREE;
    }
    w->q = 0;
    w->iterations = 0;
    w->status = DRIFTER_QP_OK;
}

/* a_c' v for constraint c (a variable bound when c < n, else row c - n of A). */
static drifter_real qp_row_dot(int n, const drifter_real *A, int c, const drifter_real *v)
{
    const drifter_real *a;
    drifter_real s = DR(0.0);
    int i;
    if (c < n)
        return v[c];
    a = A + (c - n) * n;
    for (i = 0; i < n; ++i)
        s += a[i] * v[i];
    return s;
}

/* H = L L' into R (lower part), then J = L^-T (upper triangular). Returns 0, or nonzero
   when H is not (numerically) positive definite. */
static int qp_factor(drifter_qp *w, int n, const drifter_real *H)
{
    drifter_real *L = w->R, *J = w->J;
    int i, j, k;
    for (j = 0; j < n; ++j) {
        drifter_real s = H[j * n + j];
        for (k = 0; k < j; ++k)
            s -= L[j * NMAX + k] * L[j * NMAX + k];
        if (!(s > DR(0.0)) || !DR_ISFINITE(s))
            return 1;
        s = DR_SQRT(s);
        L[j * NMAX + j] = s;
        for (i = j + 1; i < n; ++i) {
            drifter_real t = H[i * n + j];
            for (k = 0; k < j; ++k)
                t -= L[i * NMAX + k] * L[j * NMAX + k];
            L[i * NMAX + j] = t / s;
        }
    }
    /* Row k of J = L^-T is column k of L^-1: solve L y = e_k (y_i = 0 for i < k). */
    for (k = 0; k < n; ++k) {
        for (i = 0; i < k; ++i)
            J[k * NMAX + i] = DR(0.0);
        J[k * NMAX + k] = DR(1.0) / L[k * NMAX + k];
        for (i = k + 1; i < n; ++i) {
            drifter_real t = DR(0.0);
            for (j = k; j < i; ++j)
                t -= L[i * NMAX + j] * J[k * NMAX + j];
            J[k * NMAX + i] = t / L[i * NMAX + i];
        }
    }
    for (i = 0; i < NMAX * NMAX; ++i)
        w->R[i] = DR(0.0);
    return 0;
}

/* d = J' n+ for constraint c on side s. */
static void qp_direction(drifter_qp *w, int n, const drifter_real *A, int c, int s)
{
    const drifter_real *J = w->J;
    drifter_real sign = s > 0 ? DR(1.0) : DR(-1.0);
    int i, j;
    if (c < n) {
        for (j = 0; j < n; ++j)
            w->d[j] = sign * J[c * NMAX + j];
        return;
    }
    {
        const drifter_real *a = A + (c - n) * n;
        for (j = 0; j < n; ++j)
            w->d[j] = DR(0.0);
        for (i = 0; i < n; ++i) {
            drifter_real ai = sign * a[i];
            if (ai == DR(0.0))
                continue;
            for (j = 0; j < n; ++j)
                w->d[j] += J[i * NMAX + j] * ai;
        }
    }
}

/* Rotate columns j and k of J by (c, s): [J_j, J_k] <- [c J_j + s J_k, -s J_j + c J_k]. */
static void qp_rotate_J(drifter_qp *w, int n, int j, int k, drifter_real c, drifter_real s)
{
    int i;
    for (i = 0; i < n; ++i) {
        drifter_real a = w->J[i * NMAX + j], b = w->J[i * NMAX + k];
        w->J[i * NMAX + j] = c * a + s * b;
        w->J[i * NMAX + k] = -s * a + c * b;
    }
}

/* Take the constraint of d (= J' n+) into the active set as column q. */
static void qp_add(drifter_qp *w, int n, int c, int s, drifter_real mult)
{
    int j, q = w->q;
    for (j = n - 1; j > q; --j) {
        drifter_real a = w->d[j - 1], b = w->d[j], h, cs, sn;
        if (b == DR(0.0))
            continue;
        h = DR_SQRT(a * a + b * b);
        cs = a / h;
        sn = b / h;
        w->d[j - 1] = h;
        w->d[j] = DR(0.0);
        qp_rotate_J(w, n, j - 1, j, cs, sn);
    }
    for (j = 0; j <= q; ++j)
        w->R[j * NMAX + q] = w->d[j];
    w->active[q] = c;
    w->side[q] = s;
    w->u[q] = mult;
    w->q = q + 1;
}

/* Drop the active constraint in column k; R is made triangular again by rotations. */
static void qp_drop(drifter_qp *w, int n, int k)
{
    int i, j, q = w->q;
    for (j = k; j < q - 1; ++j) {
        w->active[j] = w->active[j + 1];
        w->side[j] = w->side[j + 1];
        w->u[j] = w->u[j + 1];
        for (i = 0; i <= j + 1; ++i)
            w->R[i * NMAX + j] = w->R[i * NMAX + j + 1];
    }
    /* Columns k .. q-2 now have one entry below the diagonal: rotate it away. */
    for (j = k; j < q - 1; ++j) {
        drifter_real a = w->R[j * NMAX + j], b = w->R[(j + 1) * NMAX + j], h, cs, sn;
        if (b == DR(0.0))
            continue;
        h = DR_SQRT(a * a + b * b);
        cs = a / h;
        sn = b / h;
        w->R[j * NMAX + j] = h;
        w->R[(j + 1) * NMAX + j] = DR(0.0);
        for (i = j + 1; i < q - 1; ++i) {
            drifter_real x = w->R[j * NMAX + i], y = w->R[(j + 1) * NMAX + i];
            w->R[j * NMAX + i] = cs * x + sn * y;
            w->R[(j + 1) * NMAX + i] = -sn * x + cs * y;
        }
        qp_rotate_J(w, n, j, j + 1, cs, sn);
    }
    for (i = 0; i < q; ++i)
        w->R[i * NMAX + q - 1] = DR(0.0);
    w->q = q - 1;
}

/* Add constraint c on side s (violated by viol > 0 at the iterate), dropping active
   inequalities on the way as their multipliers reach zero. Returns a status. */
static int qp_take(drifter_qp *w, int n, const drifter_real *A, const drifter_real *lower,
                   const drifter_real *upper, int c, int s, int equality)
{
    drifter_real mult = DR(0.0);
    drifter_real b = s > 0 ? lower[c] : -upper[c];
    for (;;) {
        int i, j, q = w->q, k = -1;
        drifter_real all = DR(0.0), rest = DR(0.0), t1 = DR_INF, t2 = DR_INF, t, viol, slope;
        if (++w->iterations > DRIFTER_QP_ITER_MAX)
            return DRIFTER_QP_ITERATION_LIMIT;
        viol = b - (s > 0 ? DR(1.0) : DR(-1.0)) * qp_row_dot(n, A, c, w->x);
        qp_direction(w, n, A, c, s);
        for (j = 0; j < n; ++j) {
            all += w->d[j] * w->d[j];
            if (j >= q)
                rest += w->d[j] * w->d[j];
        }
        /* Dual step r = R^-1 d[0..q-1] (back substitution). */
        for (j = q - 1; j >= 0; --j) {
            drifter_real v = w->d[j];
            for (i = j + 1; i < q; ++i)
                v -= w->R[j * NMAX + i] * w->r[i];
            w->r[j] = v / w->R[j * NMAX + j];
        }
        /* Partial step: the first active inequality whose multiplier reaches zero. */
        for (j = 0; j < q; ++j) {
            if (w->state[w->active[j]] == QP_EQUALITY || !(w->r[j] > DR(0.0)))
                continue;
            if (w->u[j] / w->r[j] < t1) {
                t1 = w->u[j] / w->r[j];
                k = j;
            }
        }
        if (rest > QP_DEPENDENT * QP_DEPENDENT * all) {
            /* Primal step = J2 J2' n+ (columns q.. of J). */
            for (i = 0; i < n; ++i) {
                drifter_real v = DR(0.0);
                for (j = q; j < n; ++j)
                    v += w->J[i * NMAX + j] * w->d[j];
                w->step[i] = v;
            }
            slope = (s > 0 ? DR(1.0) : DR(-1.0)) * qp_row_dot(n, A, c, w->step);
            if (slope > DR(0.0))
                t2 = viol / slope;
        }
        if (!(t2 < DR_INF) && !(t1 < DR_INF)) {
            /* No primal step and no multiplier to give way. An equality already met by the
               active constraints is redundant; anything else cannot be met. */
            if (equality && DR_FABS(viol) <= DRIFTER_QP_PRIMAL_TOL * (DR(1.0) + DR_FABS(b)))
                return DRIFTER_QP_OK;
            return DRIFTER_QP_INFEASIBLE;
        }
        if (t2 < DR(0.0))
            t2 = DR(0.0);
        t = t1 < t2 ? t1 : t2;
        if (t2 < DR_INF)
            for (i = 0; i < n; ++i)
                w->x[i] += t * w->step[i];
        for (j = 0; j < q; ++j)
            w->u[j] -= t * w->r[j];
        mult += t;
        if (t2 <= t1) {
            qp_add(w, n, c, s, mult);
            if (!equality)
                w->state[c] = s > 0 ? QP_AT_LOWER : QP_AT_UPPER;
            return DRIFTER_QP_OK;
        }
        /* Partial step: the blocking constraint leaves, the step to c goes on. */
        w->u[k] = DR(0.0);
        w->state[w->active[k]] = QP_FREE;
        qp_drop(w, n, k);
    }
}

static int qp_check(int n, int m, const drifter_real *H, const drifter_real *f, const drifter_real *A,
                    const drifter_real *lower, const drifter_real *upper)
{
    int i;
    if (n < 1 || n > NMAX || m < 0 || m > DRIFTER_QP_MMAX || !H || !f || !lower || !upper || (m > 0 && !A))
        return 1;
    for (i = 0; i < n * n; ++i)
        if (!DR_ISFINITE(H[i]))
            return 1;
    for (i = 0; i < n; ++i)
        if (!DR_ISFINITE(f[i]))
            return 1;
    for (i = 0; i < m * n; ++i)
        if (!DR_ISFINITE(A[i]))
            return 1;
    for (i = 0; i < n + m; ++i)
        if (DR_ISNAN(lower[i]) || DR_ISNAN(upper[i]) || lower[i] > upper[i] || lower[i] >= QP_HUGE
            || upper[i] <= -QP_HUGE)
            return 1;
    return 0;
}

static int qp_solve(drifter_qp *w, int n, int m, const drifter_real *H, const drifter_real *f,
                    const drifter_real *A, const drifter_real *lower, const drifter_real *upper)
{
    int i, j, status;
    if (qp_check(n, m, H, f, A, lower, upper))
        return DRIFTER_QP_BAD_DATA;
    if (qp_factor(w, n, H))
        return DRIFTER_QP_NOT_CONVEX;
    w->q = 0;
    for (i = 0; i < n + m; ++i)
        w->state[i] = QP_FREE;
    /* The unconstrained minimum: x = -J J' f. */
    for (j = 0; j < n; ++j) {
        drifter_real v = DR(0.0);
        for (i = 0; i <= j; ++i)
            v += w->J[i * NMAX + j] * f[i];
        w->d[j] = v;
    }
    for (i = 0; i < n; ++i) {
        drifter_real v = DR(0.0);
        for (j = i; j < n; ++j)
            v += w->J[i * NMAX + j] * w->d[j];
        w->x[i] = -v;
    }
    /* Equalities first; they stay active. */
    for (i = 0; i < n + m; ++i) {
        if (!(lower[i] == upper[i]) || !(DR_FABS(lower[i]) < QP_HUGE))
            continue;
        w->state[i] = QP_EQUALITY;
        status = qp_take(w, n, A, lower, upper, i, qp_row_dot(n, A, i, w->x) <= lower[i] ? 1 : -1, 1);
        if (status != DRIFTER_QP_OK)
            return status;
    }
    /* Then the most violated inequality, until none is. */
    for (;;) {
        int best = -1, side = 0;
        drifter_real worst = DR(0.0);
        for (i = 0; i < n + m; ++i) {
            drifter_real ai, floor, norm = DR(1.0);
            if (w->state[i] != QP_FREE)
                continue;
            ai = qp_row_dot(n, A, i, w->x);
            if (i >= n) {
                const drifter_real *a = A + (i - n) * n;
                drifter_real s = DR(0.0);
                for (j = 0; j < n; ++j)
                    s += a[j] * a[j];
                norm = s > DR(0.0) ? DR_SQRT(s) : DR(1.0);
            }
            floor = DRIFTER_QP_PRIMAL_TOL + QP_ROUNDOFF * DR_FABS(ai);
            if (lower[i] > -QP_HUGE && lower[i] - ai > floor + QP_ROUNDOFF * DR_FABS(lower[i])
                && (lower[i] - ai) / norm > worst) {
                worst = (lower[i] - ai) / norm;
                best = i;
                side = 1;
            }
            if (upper[i] < QP_HUGE && ai - upper[i] > floor + QP_ROUNDOFF * DR_FABS(upper[i])
                && (ai - upper[i]) / norm > worst) {
                worst = (ai - upper[i]) / norm;
                best = i;
                side = -1;
            }
        }
        if (best < 0)
            return DRIFTER_QP_OK;
        status = qp_take(w, n, A, lower, upper, best, side, 0);
        if (status != DRIFTER_QP_OK)
            return status;
    }
}

int drifter_qp_solve(drifter_qp *w, int n, int m, const drifter_real *H, const drifter_real *f,
                     const drifter_real *A, const drifter_real *lower, const drifter_real *upper,
                     drifter_real *z)
{
    int i, j;
    w->iterations = 0;
    w->status = qp_solve(w, n, m, H, f, A, lower, upper);
    if (w->status == DRIFTER_QP_OK)
        for (i = 0; i < n; ++i)
            if (!DR_ISFINITE(w->x[i]))
                w->status = DRIFTER_QP_INFEASIBLE;
    if (w->status != DRIFTER_QP_OK)
        return w->status;
    for (i = 0; i < n + m; ++i)
        w->lam[i] = DR(0.0);
    for (j = 0; j < w->q; ++j)
        w->lam[w->active[j]] = w->side[j] > 0 ? -w->u[j] : w->u[j];
    for (i = 0; i < n; ++i)
        z[i] = w->x[i];
    return DRIFTER_QP_OK;
}
