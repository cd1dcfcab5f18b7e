/* drifter_qpb: the dual active-set method of Goldfarb and Idnani over the free variables.
 *
 * The method: start at a minimum over a working set (dual feasible: every multiplier of the
 * right sign) and add the most violated constraint, dropping those whose multipliers would
 * turn negative, so every iterate is optimal for the constraints it has taken in.
 *
 * With the bound variables B fixed, the free ones F carry the Cholesky factor L of H_FF, in
 * the order they were freed (perm): freeing a variable appends a row to L, binding one
 * removes its row and column and restores the trailing block by Givens rotations (a rank-one
 * update). The active rows' normals n_g (their free part) enter as Y = L^-1 N_gF and the
 * Schur complement Y'Y = chol(S). Adding the constraint with normal n_p moves the iterate
 * along s (s_B = 0, s_F = L^-T (v + Y r_g), v = L^-1 n_pF, r_g = -(Y'Y)^-1 Y'v) and the
 * multipliers along r (r_g for the rows, the residual of H s - n_p on the bounds); a partial
 * step drops the inequality whose multiplier reaches zero first and goes on; n_p's =
 * |v + Y r_g|^2. Normals: sigma a for the constraint a'z >= lower (sigma = 1) or a'z <= upper
 * (sigma = -1); H z + f = sum mu_i n_i with mu >= 0. See the header for the interface. */
#include "drifter_qp.h"

#define NMAX DRIFTER_QP_NMAX
/* A bound at or beyond this is no bound (as in DAQP). */
#define QP_HUGE DR(1e30)
/* Beyond the tolerance, a violation must exceed the rounding of a'z and its bound to count. */
#define QP_ROUNDOFF (DR(16.0) * DR_EPS)

/* Constraint states. */
#define QP_FREE 0
#define QP_AT_LOWER 1
#define QP_AT_UPPER (-1)

#define PK(i, k) ((i) * ((i) + 1) / 2 + (k))
#define QPB_EQUALITY 2
/* A step whose n_p's = |v + Y r_g|^2 is below this fraction of |v|^2 is taken as none (the
   constraint depends on the active ones): v + Y r_g cancels, its rounding grows with the
   condition of Y'Y, so the test sits well above eps^2 (an angle of about 1e-6 in double). */
#define QPB_DEPENDENT (DR(1e4) * DR_EPS)
/* A row of the start whose Schur pivot^2 is below this fraction of its |y|^2 is left out (the
   method takes it in later if it is violated). */
#define QPB_START_DEPENDENT (DR(1e5) * DR_EPS)

typedef struct {
    int n, m;
    const drifter_real *H, *f, *A, *lower, *upper;
    const int *row_start, *len, *guess;
} qpb_data;

void drifter_qpb_init(drifter_qpb *w)
{
    int i;
    for (i = 0; i < DRIFTER_QPB_PACKED; ++i)
        w->L[i] = DR(0.0);
    for (i = 0; i < DRIFTER_QP_ROWS_MAX * DRIFTER_QP_NMAX; ++i)
        w->Y[i] = DR(0.0);
    for (i = 0; i < DRIFTER_QP_ROWS_MAX * (DRIFTER_QP_ROWS_MAX + 1) / 2; ++i)
        w->S[i] = DR(0.0);
    for (i = 0; i < NMAX; ++i) {
        w->x[i] = w->s[i] = w->v[i] = w->u[i] = DR(0.0);
        w->perm[i] = i;
        w->pos[i] = i;
    }
    for (i = 0; i < DRIFTER_QP_ROWS_MAX; ++i) {
        w->rg[i] = DR(0.0);
        w->rows[i] = -1;
    }
    for (i = 0; i < NMAX; ++i)
        w->r[i] = DR(0.0);
    for (i = 0; i < NMAX + DRIFTER_QP_MMAX; ++i) {
        w->mu[i] = DR(0.0);
        w->state[i] = QP_FREE;
    }
    for (i = 0; i < DRIFTER_QP_MMAX; ++i)
        w->ax[i] = w->norm[i] = DR(0.0);
    w->nf = w->ng = w->iterations = 0;
    w->ax_stale = w->row_work = 0;
    w->status = DRIFTER_QP_OK;
}

static drifter_real qpb_h(const qpb_data *d, int i, int k)
{
    return i >= k ? d->H[PK(i, k)] : d->H[PK(k, i)];
}

/* Row c (0 .. m-1) of A and its length. */
static const drifter_real *qpb_row(const qpb_data *d, int c, int *len)
{
    if (!d->len) {
        *len = d->n;
        return d->A + c * d->n;
    }
    *len = d->len[c];
    return d->A + d->row_start[c];
}

/* Coefficient of variable j in constraint c (a bound when c < n). */
static drifter_real qpb_coef(const qpb_data *d, int c, int j)
{
    int len;
    const drifter_real *a;
    if (c < d->n)
        return c == j ? DR(1.0) : DR(0.0);
    a = qpb_row(d, c - d->n, &len);
    return j < len ? a[j] : DR(0.0);
}

static drifter_real qpb_sigma(int state)
{
    return state == QP_AT_UPPER ? DR(-1.0) : DR(1.0);
}

static drifter_real qpb_bound(const qpb_data *d, int c, int state)
{
    return state == QP_AT_UPPER ? d->upper[c] : d->lower[c];
}

/* out[i] = row i . x (squares: row i . row i) for every row; a row that extends the row
   before it in the same storage continues that row's sum (the same sum, term by term). */
static void qpb_rows_dot(const qpb_data *d, const drifter_real *x, int squares, drifter_real *out)
{
    int i, k, len, prev_len = 0;
    const drifter_real *a, *prev = 0;
    for (i = 0; i < d->m; ++i) {
        drifter_real s = DR(0.0);
        a = qpb_row(d, i, &len);
        k = 0;
        if (a == prev && len >= prev_len) {
            s = out[i - 1];
            k = prev_len;
        }
        for (; k < len; ++k)
            s += a[k] * (squares ? a[k] : x[k]);
        out[i] = s;
        prev = a;
        prev_len = len;
    }
}

/* Solve L y = b in place (b zero before index from), L packed lower of size nf. */
static void qpb_forward(const drifter_real *L, int nf, drifter_real *y, int from)
{
    int a, k;
    for (a = from; a < nf; ++a) {
        drifter_real t = y[a];
        const drifter_real *row = L + PK(a, 0);
        for (k = from; k < a; ++k)
            t -= row[k] * y[k];
        y[a] = t / row[a];
    }
}

/* Solve L' x = y in place. */
static void qpb_back(const drifter_real *L, int nf, drifter_real *y)
{
    int a, k;
    for (a = nf - 1; a >= 0; --a) {
        drifter_real t = y[a];
        for (k = a + 1; k < nf; ++k)
            t -= L[PK(k, a)] * y[k];
        y[a] = t / L[PK(a, a)];
    }
}

/* L L' = H_FF for the free variables in perm; nonzero when not positive definite. */
static int qpb_factor(drifter_qpb *w, const qpb_data *d)
{
    int a, b, k;
    for (a = 0; a < w->nf; ++a) {
        drifter_real *ra = w->L + PK(a, 0);
        for (b = 0; b <= a; ++b) {
            const drifter_real *rb = w->L + PK(b, 0);
            drifter_real t = qpb_h(d, w->perm[a], w->perm[b]);
            for (k = 0; k < b; ++k)
                t -= ra[k] * rb[k];
            if (b < a) {
                ra[b] = t / rb[b];
            } else {
                if (!(t > DR(0.0)) || !DR_ISFINITE(t))
                    return 1;
                ra[a] = DR_SQRT(t);
            }
        }
    }
    return 0;
}

/* chol(Y'Y) of the active rows; nonzero when a pivot^2 is at most tol times its row's |y|^2
   (the rows depend on each other over F; tol 0: only a pivot that is not positive). */
static int qpb_schur_tol(drifter_qpb *w, drifter_real tol)
{
    int a, b, k, j;
    for (a = 0; a < w->ng; ++a) {
        const drifter_real *ya = w->Y + a * NMAX;
        drifter_real *ra = w->S + PK(a, 0);
        for (b = 0; b <= a; ++b) {
            const drifter_real *yb = w->Y + b * NMAX, *rb = w->S + PK(b, 0);
            drifter_real t = DR(0.0), full;
            for (j = 0; j < w->nf; ++j)
                t += ya[j] * yb[j];
            full = t;
            for (k = 0; k < b; ++k)
                t -= ra[k] * rb[k];
            if (b < a) {
                ra[b] = t / rb[b];
            } else {
                if (!(t > tol * full))
                    return 1;
                ra[a] = DR_SQRT(t);
            }
        }
    }
    return 0;
}

static int qpb_schur(drifter_qpb *w)
{
    return qpb_schur_tol(w, DR(0.0));
}

/* y = L^-1 n_F of constraint c on side state (in the factor's order). */
static void qpb_normal(const drifter_qpb *w, const qpb_data *d, int c, int state, drifter_real *y)
{
    drifter_real sigma = qpb_sigma(state);
    int a, from = 0;
    for (a = 0; a < w->nf; ++a)
        y[a] = DR(0.0);
    if (c < d->n) {
        from = w->pos[c];
        y[from] = sigma;
    } else {
        for (a = 0; a < w->nf; ++a)
            y[a] = sigma * qpb_coef(d, c, w->perm[a]);
    }
    qpb_forward(w->L, w->nf, y, from);
}

/* Free the bound variable c: a row appended to L (and to each Y). Nonzero: not PD. */
static int qpb_free(drifter_qpb *w, const qpb_data *d, int c)
{
    int a = w->nf, b, g;
    drifter_real *l = w->L + PK(a, 0), t;
    for (b = 0; b < a; ++b)
        l[b] = qpb_h(d, c, w->perm[b]);
    qpb_forward(w->L, a, l, 0);
    t = qpb_h(d, c, c);
    for (b = 0; b < a; ++b)
        t -= l[b] * l[b];
    if (!(t > DR(0.0)) || !DR_ISFINITE(t))
        return 1;
    l[a] = DR_SQRT(t);
    for (g = 0; g < w->ng; ++g) {
        drifter_real *y = w->Y + g * NMAX;
        int row = w->rows[g];
        drifter_real e = qpb_sigma(w->state[row]) * qpb_coef(d, row, c);
        for (b = 0; b < a; ++b)
            e -= l[b] * y[b];
        y[a] = e / l[a];
    }
    w->perm[a] = c;
    w->pos[c] = a;
    w->nf = a + 1;
    return qpb_schur(w);
}

/* Bind the free variable c: its row and column leave L, the rest is rotated triangular. */
static int qpb_bind(drifter_qpb *w, int c)
{
    int p = w->pos[c], nf = w->nf, K = nf - p - 1, a, j, k, i, g;
    drifter_real *x = w->u, e[DRIFTER_QP_ROWS_MAX];
    for (k = 0; k < K; ++k)
        x[k] = w->L[PK(p + 1 + k, p)];
    for (g = 0; g < w->ng; ++g) {
        drifter_real *y = w->Y + g * NMAX;
        e[g] = y[p];
        for (j = p; j < nf - 1; ++j)
            y[j] = y[j + 1];
    }
    /* Compact: row a > p becomes row a - 1 without column p (the copy runs forward). */
    for (a = p + 1; a < nf; ++a) {
        drifter_real *dst = w->L + PK(a - 1, 0);
        const drifter_real *src = w->L + PK(a, 0);
        for (j = 0; j < p; ++j)
            dst[j] = src[j];
        for (j = p; j < a; ++j)
            dst[j] = src[j + 1];
    }
    for (a = p; a < nf - 1; ++a) {
        w->perm[a] = w->perm[a + 1];
        w->pos[w->perm[a]] = a;
    }
    w->pos[c] = -1;
    w->nf = nf - 1;
    /* L22 L22' + x x' by rotations of [L22 x] (and of [y2 e] for each row). */
    for (k = 0; k < K; ++k) {
        int kk = p + k;
        drifter_real lkk = w->L[PK(kk, kk)], h, cs, sn;
        if (x[k] == DR(0.0))
            continue;
        h = DR_SQRT(lkk * lkk + x[k] * x[k]);
        cs = lkk / h;
        sn = x[k] / h;
        w->L[PK(kk, kk)] = h;
        for (i = k + 1; i < K; ++i) {
            drifter_real *li = w->L + PK(p + i, kk), lv = *li;
            *li = cs * lv + sn * x[i];
            x[i] = -sn * lv + cs * x[i];
        }
        for (g = 0; g < w->ng; ++g) {
            drifter_real *y = w->Y + g * NMAX, yk = y[kk];
            y[kk] = cs * yk + sn * e[g];
            e[g] = -sn * yk + cs * e[g];
        }
    }
    return qpb_schur(w);
}

/* Take row c (its L^-1 n_F in v) into the active rows; tol as qpb_schur_tol's (a row of
   the start that depends on the others is left out: its pivot^2 carries rounding of the
   order of eps |y|^2, so the test is well above that). */
static int qpb_add_row(drifter_qpb *w, int c, const drifter_real *v, drifter_real tol)
{
    int j;
    drifter_real *y;
    if (w->ng >= DRIFTER_QP_ROWS_MAX)
        return DRIFTER_QP_WORKSPACE;
    y = w->Y + w->ng * NMAX;
    for (j = 0; j < w->nf; ++j)
        y[j] = v[j];
    w->rows[w->ng++] = c;
    if (qpb_schur_tol(w, tol)) {
        w->ng -= 1;
        qpb_schur(w);
        return DRIFTER_QP_INFEASIBLE; /* dependent: never taken in by the method itself */
    }
    return DRIFTER_QP_OK;
}

static void qpb_drop_row(drifter_qpb *w, int g)
{
    int j, k;
    for (k = g; k < w->ng - 1; ++k) {
        w->rows[k] = w->rows[k + 1];
        for (j = 0; j < w->nf; ++j)
            w->Y[k * NMAX + j] = w->Y[(k + 1) * NMAX + j];
    }
    w->ng -= 1;
    qpb_schur(w);
}

/* Solve chol(S) chol(S)' x = b in place (size ng). */
static void qpb_schur_solve(const drifter_qpb *w, drifter_real *b)
{
    qpb_forward(w->S, w->ng, b, 0);
    qpb_back(w->S, w->ng, b);
}

/* The minimum over the working set: x, and mu of its constraints. */
static void qpb_point(drifter_qpb *w, const qpb_data *d)
{
    int n = d->n, a, g, i, j;
    drifter_real *y0 = w->u, *mg = w->rg;
    for (i = 0; i < n; ++i)
        if (w->pos[i] < 0)
            w->x[i] = qpb_bound(d, i, w->state[i]);
    for (a = 0; a < w->nf; ++a) {
        int fi = w->perm[a];
        drifter_real t = d->f[fi];
        for (j = 0; j < n; ++j)
            if (w->pos[j] < 0)
                t += qpb_h(d, fi, j) * w->x[j];
        y0[a] = t;
    }
    qpb_forward(w->L, w->nf, y0, 0);
    for (g = 0; g < w->ng; ++g) {
        int row = w->rows[g];
        drifter_real sigma = qpb_sigma(w->state[row]), t = sigma * qpb_bound(d, row, w->state[row]);
        const drifter_real *y = w->Y + g * NMAX;
        for (j = 0; j < n; ++j)
            if (w->pos[j] < 0)
                t -= sigma * qpb_coef(d, row, j) * w->x[j];
        for (a = 0; a < w->nf; ++a)
            t += y[a] * y0[a];
        mg[g] = t;
    }
    qpb_schur_solve(w, mg);
    for (a = 0; a < w->nf; ++a) {
        drifter_real t = -y0[a];
        for (g = 0; g < w->ng; ++g)
            t += w->Y[g * NMAX + a] * mg[g];
        y0[a] = t;
    }
    qpb_back(w->L, w->nf, y0);
    for (a = 0; a < w->nf; ++a)
        w->x[w->perm[a]] = y0[a];
    for (g = 0; g < w->ng; ++g)
        w->mu[w->rows[g]] = mg[g];
    w->ax_stale = 1;
    for (i = 0; i < n; ++i) {
        drifter_real t;
        if (w->pos[i] >= 0)
            continue;
        t = d->f[i];
        for (j = 0; j < n; ++j)
            t += qpb_h(d, i, j) * w->x[j];
        for (g = 0; g < w->ng; ++g)
            t -= mg[g] * qpb_sigma(w->state[w->rows[g]]) * qpb_coef(d, w->rows[g], i);
        w->mu[i] = qpb_sigma(w->state[i]) * t;
    }
}

/* The step of adding constraint p on side state: s, r (of the active ones), v = L^-1 n_pF.
   Returns n_p's (= |v + Y r_g|^2) and in *vv |v|^2. */
static drifter_real qpb_direction(drifter_qpb *w, const qpb_data *d, int p, int state, drifter_real *vv)
{
    int n = d->n, a, g, i;
    drifter_real *v = w->v, *u = w->u, slope = DR(0.0), sp = qpb_sigma(state);
    qpb_normal(w, d, p, state, v);
    *vv = DR(0.0);
    for (a = 0; a < w->nf; ++a)
        *vv += v[a] * v[a];
    for (g = 0; g < w->ng; ++g) {
        const drifter_real *y = w->Y + g * NMAX;
        drifter_real t = DR(0.0);
        for (a = 0; a < w->nf; ++a)
            t += y[a] * v[a];
        w->rg[g] = -t;
    }
    qpb_schur_solve(w, w->rg);
    for (a = 0; a < w->nf; ++a) {
        drifter_real t = v[a];
        for (g = 0; g < w->ng; ++g)
            t += w->Y[g * NMAX + a] * w->rg[g];
        u[a] = t;
        slope += t * t;
    }
    qpb_back(w->L, w->nf, u);
    for (i = 0; i < n; ++i)
        w->s[i] = DR(0.0);
    for (a = 0; a < w->nf; ++a)
        w->s[w->perm[a]] = u[a];
    for (i = 0; i < n; ++i) {
        drifter_real t;
        if (w->pos[i] >= 0)
            continue;
        t = -sp * qpb_coef(d, p, i);
        for (a = 0; a < w->nf; ++a)
            t += qpb_h(d, i, w->perm[a]) * u[a];
        for (g = 0; g < w->ng; ++g)
            t -= w->rg[g] * qpb_sigma(w->state[w->rows[g]]) * qpb_coef(d, w->rows[g], i);
        w->r[i] = qpb_sigma(w->state[i]) * t;
    }
    return slope;
}

/* Value of constraint c at x (a row's from ax, kept up to date with x). */
static drifter_real qpb_value(drifter_qpb *w, const qpb_data *d, int c)
{
    if (c < d->n)
        return w->x[c];
    if (w->ax_stale) {
        qpb_rows_dot(d, w->x, 0, w->ax);
        w->ax_stale = 0;
    }
    return w->ax[c - d->n];
}

/* The dual step (qpb_direction's) of the active constraint at position idx: bound idx (idx <
   n), else the active row idx - n. */
static drifter_real qpb_dual_step(const drifter_qpb *w, int n, int idx)
{
    return idx < n ? w->r[idx] : w->rg[idx - n];
}

/* ax += t A s for the step s (nonzero on the free variables only). */
static void qpb_rows_step(drifter_qpb *w, const qpb_data *d, drifter_real t)
{
    int i, a, len;
    if (w->ax_stale || d->m * w->nf > w->row_work) {
        w->ax_stale = 1; /* cheaper found again when needed */
        return;
    }
    for (i = 0; i < d->m; ++i) {
        const drifter_real *row = qpb_row(d, i, &len);
        drifter_real as = DR(0.0);
        for (a = 0; a < w->nf; ++a) {
            int j = w->perm[a];
            if (j < len)
                as += row[j] * w->s[j];
        }
        w->ax[i] += t * as;
    }
}

/* Remove active constraint k (inequality) from the working set. */
static int qpb_remove(drifter_qpb *w, const qpb_data *d, int k)
{
    int g;
    w->mu[k] = DR(0.0);
    w->state[k] = QP_FREE;
    if (k < d->n)
        return qpb_free(w, d, k) ? DRIFTER_QP_NOT_CONVEX : DRIFTER_QP_OK;
    for (g = 0; g < w->ng; ++g)
        if (w->rows[g] == k)
            break;
    qpb_drop_row(w, g);
    return DRIFTER_QP_OK;
}

/* Add constraint p on side state (violated), dropping inequalities on the way. */
static int qpb_take(drifter_qpb *w, const qpb_data *d, int p, int state, int equality)
{
    int n = d->n, i, status;
    drifter_real mult = DR(0.0), sp = qpb_sigma(state), b = sp * qpb_bound(d, p, state);
    for (;;) {
        int k = -1, idx;
        drifter_real t1 = DR_INF, t2 = DR_INF, t, vv, slope, viol, rk = DR(0.0);
        if (++w->iterations > DRIFTER_QP_ITER_MAX)
            return DRIFTER_QP_ITERATION_LIMIT;
        viol = b - sp * qpb_value(w, d, p);
        slope = qpb_direction(w, d, p, state, &vv);
        for (idx = 0; idx < n + w->ng; ++idx) {
            int c = idx < n ? idx : w->rows[idx - n];
            drifter_real rc = qpb_dual_step(w, n, idx);
            if ((idx < n && w->pos[c] >= 0) || w->state[c] == QPB_EQUALITY || !(rc < DR(0.0)))
                continue;
            /* mu / -r < t1 without a division a candidate (soft-float divisions are dear) */
            if (k < 0 || w->mu[c] * -rk < w->mu[k] * -rc) {
                k = c;
                rk = rc;
            }
        }
        if (k >= 0)
            t1 = w->mu[k] / -rk;
        if (vv > DR(0.0) && slope > QPB_DEPENDENT * vv)
            t2 = viol / slope;
        if (!(t2 < DR_INF) && !(t1 < DR_INF)) {
            if (equality && DR_FABS(viol) <= DRIFTER_QP_PRIMAL_TOL * (DR(1.0) + DR_FABS(b)))
                return DRIFTER_QP_OK;
            return DRIFTER_QP_INFEASIBLE;
        }
        if (t2 < DR(0.0))
            t2 = DR(0.0);
        t = t1 < t2 ? t1 : t2;
        if (t2 < DR_INF) {
            for (i = 0; i < n; ++i)
                w->x[i] += t * w->s[i];
            qpb_rows_step(w, d, t);
        }
        for (idx = 0; idx < n + w->ng; ++idx) {
            int c = idx < n ? idx : w->rows[idx - n];
            if (idx >= n || w->pos[c] < 0)
                w->mu[c] += t * qpb_dual_step(w, n, idx);
        }
        mult += t;
        if (t2 <= t1) {
            w->state[p] = equality ? QPB_EQUALITY : state;
            w->mu[p] = mult;
            if (p < n)
                return qpb_bind(w, p) ? DRIFTER_QP_INFEASIBLE : DRIFTER_QP_OK;
            status = qpb_add_row(w, p, w->v, DR(0.0));
            if (status != DRIFTER_QP_OK)
                w->state[p] = QP_FREE;
            return status;
        }
        status = qpb_remove(w, d, k);
        if (status != DRIFTER_QP_OK)
            return status;
    }
}

static int qpb_check(const qpb_data *d)
{
    int i, k, n = d->n, m = d->m;
    if (n < 1 || n > NMAX || m < 0 || m > DRIFTER_QP_MMAX || !d->H || !d->f || !d->lower || !d->upper
        || (m > 0 && !d->A) || (!d->row_start != !d->len))
        return 1;
    for (i = 0; i < n * (n + 1) / 2; ++i)
        if (!DR_ISFINITE(d->H[i]))
            return 1;
    for (i = 0; i < n; ++i)
        if (!DR_ISFINITE(d->f[i]))
            return 1;
    for (i = 0; i < m; ++i) {
        int len;
        const drifter_real *a;
        if (d->len && (d->len[i] < 0 || d->len[i] > n || d->row_start[i] < 0))
            return 1;
        a = qpb_row(d, i, &len);
        for (k = 0; k < len; ++k)
            if (!DR_ISFINITE(a[k]))
                return 1;
    }
    for (i = 0; i < n + m; ++i)
        if (DR_ISNAN(d->lower[i]) || DR_ISNAN(d->upper[i]) || d->lower[i] > d->upper[i]
            || d->lower[i] >= QP_HUGE || d->upper[i] <= -QP_HUGE)
            return 1;
    return 0;
}

/* The most violated constraint outside the working set: a bound if any, else a row. */
static int qpb_pick(drifter_qpb *w, const qpb_data *d, int *side)
{
    int i, n = d->n, best = -1, rows_done = 0;
    drifter_real worst = DR(0.0);
    for (;;) {
        int from = rows_done ? n : 0, to = rows_done ? n + d->m : n;
        for (i = from; i < to; ++i) {
            drifter_real ai, floor, lo = d->lower[i], up = d->upper[i], norm = DR(1.0);
            if (i < n ? w->pos[i] < 0 : w->state[i] != QP_FREE)
                continue;
            ai = i < n ? w->x[i] : w->ax[i - n];
            if (i >= n)
                norm = w->norm[i - n];
            floor = DRIFTER_QP_PRIMAL_TOL + QP_ROUNDOFF * DR_FABS(ai);
            if (lo > -QP_HUGE && lo - ai > floor + QP_ROUNDOFF * DR_FABS(lo) && (lo - ai) / norm > worst) {
                worst = (lo - ai) / norm;
                best = i;
                *side = QP_AT_LOWER;
            }
            if (up < QP_HUGE && ai - up > floor + QP_ROUNDOFF * DR_FABS(up) && (ai - up) / norm > worst) {
                worst = (ai - up) / norm;
                best = i;
                *side = QP_AT_UPPER;
            }
        }
        if (best >= 0 || rows_done || d->m == 0)
            return best;
        if (w->ax_stale) {
            qpb_rows_dot(d, w->x, 0, w->ax);
            w->ax_stale = 0;
        }
        rows_done = 1;
    }
}

static int qpb_solve(drifter_qpb *w, const qpb_data *d)
{
    int n = d->n, m = d->m, i, g, status;
    if (qpb_check(d))
        return DRIFTER_QP_BAD_DATA;
    w->iterations = 1;
    w->ng = 0;
    w->nf = 0;
    /* The working set to start from: equalities, then the guess (bounds it can meet). */
    for (i = 0; i < n + m; ++i) {
        int guess = d->guess ? d->guess[i] : 0;
        w->state[i] = QP_FREE;
        w->mu[i] = DR(0.0);
        if (i < n)
            w->r[i] = DR(0.0);
        if (d->lower[i] == d->upper[i])
            w->state[i] = QPB_EQUALITY;
        else if (guess > 0 && d->lower[i] > -QP_HUGE)
            w->state[i] = QP_AT_LOWER;
        else if (guess < 0 && d->upper[i] < QP_HUGE)
            w->state[i] = QP_AT_UPPER;
    }
    for (i = 0; i < n; ++i) {
        w->pos[i] = -1;
        if (w->state[i] == QP_FREE) {
            w->perm[w->nf] = i;
            w->pos[i] = w->nf++;
        }
    }
    if (qpb_factor(w, d))
        return DRIFTER_QP_NOT_CONVEX;
    w->row_work = 0;
    for (i = 0; i < m; ++i) {
        int len, prev_len = 0;
        const drifter_real *a = qpb_row(d, i, &len), *prev = i > 0 ? qpb_row(d, i - 1, &prev_len) : 0;
        w->row_work += (a == prev && len >= prev_len) ? len - prev_len : len;
    }
    if (m > 0) {
        qpb_rows_dot(d, w->x, 1, w->norm);
        for (i = 0; i < m; ++i)
            w->norm[i] = w->norm[i] > DR(0.0) ? DR_SQRT(w->norm[i]) : DR(1.0);
    }
    /* Rows of the start: equalities first, those that depend on the others left out. */
    for (g = 0; g < 2; ++g)
        for (i = n; i < n + m; ++i) {
            if (w->state[i] == QP_FREE || (g == 0) != (w->state[i] == QPB_EQUALITY))
                continue;
            qpb_normal(w, d, i, w->state[i], w->v);
            status = w->nf > 0 ? qpb_add_row(w, i, w->v, QPB_START_DEPENDENT) : DRIFTER_QP_INFEASIBLE;
            if (status == DRIFTER_QP_WORKSPACE && g == 0)
                return status;
            if (status != DRIFTER_QP_OK)
                w->state[i] = g == 0 ? -QPB_EQUALITY : QP_FREE; /* an equality to take in later */
        }
    qpb_point(w, d);
    /* Dual feasibility: the inequality with the most negative multiplier leaves, and the
       minimum over the rest is found again, until none is negative. */
    for (;;) {
        int k = -1;
        drifter_real most = DR(0.0);
        for (i = 0; i < n + m; ++i)
            if ((w->state[i] == QP_AT_LOWER || w->state[i] == QP_AT_UPPER) && (i >= n || w->pos[i] < 0)
                && w->mu[i] < most) {
                most = w->mu[i];
                k = i;
            }
        if (k < 0)
            break;
        if (++w->iterations > DRIFTER_QP_ITER_MAX)
            return DRIFTER_QP_ITERATION_LIMIT;
        /* Without k the minimum is where the path of k's multiplier (the step of adding k to
           the rest) meets zero: x - mu_k s, mu - mu_k r; cheaper than solving again. */
        {
            int side = w->state[k];
            drifter_real mk = w->mu[k], vv;
            status = qpb_remove(w, d, k);
            if (status != DRIFTER_QP_OK)
                return status;
            (void)qpb_direction(w, d, k, side, &vv);
            for (i = 0; i < n; ++i)
                w->x[i] -= mk * w->s[i];
            qpb_rows_step(w, d, -mk);
            for (g = 0; g < n + w->ng; ++g) {
                int c = g < n ? g : w->rows[g - n];
                if (g >= n || w->pos[c] < 0)
                    w->mu[c] -= mk * qpb_dual_step(w, n, g);
            }
        }
    }
    if (w->iterations > DRIFTER_QP_ITER_MAX)
        return DRIFTER_QP_ITERATION_LIMIT;
    /* Equality rows that depended on the start's constraints. */
    for (i = n; i < n + m; ++i) {
        if (w->state[i] != -QPB_EQUALITY)
            continue;
        w->state[i] = QP_FREE;
        status = qpb_take(w, d, i, qpb_value(w, d, i) <= d->lower[i] ? QP_AT_LOWER : QP_AT_UPPER, 1);
        if (status != DRIFTER_QP_OK)
            return status;
    }
    /* Goldfarb-Idnani from there: the most violated constraint in, until none is. */
    for (;;) {
        int side = 0, best = qpb_pick(w, d, &side);
        if (best < 0)
            return DRIFTER_QP_OK;
        status = qpb_take(w, d, best, side, 0);
        if (status != DRIFTER_QP_OK)
            return status;
    }
}

int drifter_qpb_solve(drifter_qpb *w, int n, int m, const drifter_real *Hp, const drifter_real *f,
                      const drifter_real *A, const int *row_start, const int *row_len,
                      const drifter_real *lower, const drifter_real *upper, const int *start,
                      drifter_real *z)
{
    qpb_data d;
    int i;
    d.n = n;
    d.m = m;
    d.H = Hp;
    d.f = f;
    d.A = A;
    d.lower = lower;
    d.upper = upper;
    d.row_start = row_start;
    d.len = row_len;
    d.guess = start;
    w->status = qpb_solve(w, &d);
    if (w->status == DRIFTER_QP_OK)
        for (i = 0; i < n; ++i)
            if (!DR_ISFINITE(w->x[i]))
                w->status = DRIFTER_QP_INFEASIBLE;
    if (w->status != DRIFTER_QP_OK)
        return w->status;
    for (i = 0; i < n + m; ++i)
        w->mu[i] = w->state[i] == QP_FREE ? DR(0.0) : -qpb_sigma(w->state[i]) * w->mu[i];
    for (i = 0; i < n; ++i)
        z[i] = w->x[i];
    return w->status;
}
