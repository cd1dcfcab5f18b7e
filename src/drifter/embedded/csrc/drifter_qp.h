/* drifter_qp: a small strictly convex QP by a dual active-set method (drifter_qpb).
 *
 *     minimize    1/2 z'Hz + f'z
 *     subject to  lower <= [z; A z] <= upper
 *
 * H is n x n, symmetric positive definite, packed: its lower triangle row by row, H[i][k]
 * (k <= i) at i (i + 1) / 2 + k. A has m rows: row i holds row_len[i] leading entries (the
 * rest of the row is zero) and starts at A + row_start[i]; rows may share storage (a row that
 * extends the row before it in the same storage is evaluated from that row's value);
 * row_start and row_len NULL: A is m x n row-major (A may be NULL when m == 0). lower and
 * upper have n + m entries, the first n bounding the variables, the rest the rows of A. A
 * missing side is -INFINITY / INFINITY (any bound at or beyond +-1e30 counts as missing);
 * lower == upper is an equality.
 *
 * The method is that of Goldfarb and Idnani, on the free variables: a variable at a bound is
 * eliminated (the method keeps the Cholesky factor of the Hessian of the free variables,
 * updated as a variable is bound or freed, and the active rows in a Schur complement), so a
 * solve with few free variables is cheap. It starts from a working set (start: n + m
 * entries, +1 at the lower bound, -1 at the upper, 0 not; NULL: none), typically the last
 * solve's: the guess is made dual feasible (constraints whose multipliers have the wrong sign
 * leave, one at a time) and the method goes on from there, adding the most violated
 * constraint (a violated variable bound before any violated row) and dropping those whose
 * multipliers would turn negative, so every iterate is optimal for the constraints it has
 * taken in. It ends when no constraint is violated by more than DRIFTER_QP_PRIMAL_TOL (plus
 * the rounding of its bound); the answer is then the exact minimum over the working set: the
 * problem's unique solution, up to constraints violated by less than the tolerance (DAQP's
 * primal_tol, 1e-6 by default, works the same way: set DRIFTER_QP_PRIMAL_TOL to 1e-6 to
 * leave out what DAQP leaves out). The answer does not depend on the start beyond the
 * tolerance.
 *
 * drifter_qpb_solve returns 0 when solved (z written) and one of the nonzero codes below
 * otherwise (z untouched): infeasible, iteration limit, bad data (sizes beyond the
 * workspace, NaN or infinite data, lower > upper), H not positive definite, or more rows
 * active at once than the workspace holds.
 *
 * Sizes (drifter_config.h): DRIFTER_QP_NMAX variables, DRIFTER_QP_MMAX rows, and at most
 * DRIFTER_QP_ROWS_MAX rows active at once (default DRIFTER_QP_NMAX). Optional:
 * DRIFTER_QP_ITER_MAX (the start, constraint additions and removals per solve, default 1000)
 * and DRIFTER_QP_PRIMAL_TOL (absolute, default 1e-9; 1e-5 in single precision).
 *
 * No dynamic memory, no global state: everything lives in the caller's drifter_qpb. After a
 * solve, state holds the working set (+1 lower, -1 upper, 2 an equality, 0 inactive; a start
 * for the next solve), mu the multipliers in the convention H z + f + [I; A]' mu = 0
 * (positive at an upper bound, negative at a lower one, 0 for an inactive constraint) and
 * iterations 1 (the start) plus the additions and removals. */
#ifndef DRIFTER_QP_H
#define DRIFTER_QP_H

#include "drifter_common.h"

#ifndef DRIFTER_QP_NMAX
#error "drifter_config.h must define DRIFTER_QP_NMAX (the most QP variables)"
#endif
#ifndef DRIFTER_QP_MMAX
#error "drifter_config.h must define DRIFTER_QP_MMAX (the most QP rows)"
#endif
#ifndef DRIFTER_QP_ITER_MAX
#define DRIFTER_QP_ITER_MAX 1000
#endif
#ifndef DRIFTER_QP_PRIMAL_TOL
#ifdef DRIFTER_SINGLE
#define DRIFTER_QP_PRIMAL_TOL DR(1e-5)
#else
#define DRIFTER_QP_PRIMAL_TOL DR(1e-9)
#endif
#endif
#ifndef DRIFTER_QP_ROWS_MAX
#define DRIFTER_QP_ROWS_MAX DRIFTER_QP_NMAX
#endif

#define DRIFTER_QP_OK 0
#define DRIFTER_QP_INFEASIBLE 1
#define DRIFTER_QP_ITERATION_LIMIT 2
#define DRIFTER_QP_BAD_DATA 3
#define DRIFTER_QP_NOT_CONVEX 4
#define DRIFTER_QP_WORKSPACE 5

#define DRIFTER_QPB_PACKED (DRIFTER_QP_NMAX * (DRIFTER_QP_NMAX + 1) / 2)

/* The workspace (the caller owns it; drifter_qpb_init before the first solve). */
typedef struct {
    drifter_real L[DRIFTER_QPB_PACKED];   /* Cholesky factor of H over the free variables, packed */
    drifter_real Y[DRIFTER_QP_ROWS_MAX * DRIFTER_QP_NMAX];  /* L^-1 (active row normals), by row */
    drifter_real S[DRIFTER_QP_ROWS_MAX * (DRIFTER_QP_ROWS_MAX + 1) / 2];  /* chol(Y'Y), packed */
    drifter_real x[DRIFTER_QP_NMAX];      /* the iterate */
    drifter_real s[DRIFTER_QP_NMAX];      /* primal step */
    drifter_real v[DRIFTER_QP_NMAX];      /* L^-1 of the constraint being added (free part) */
    drifter_real u[DRIFTER_QP_NMAX];      /* scratch of the free variables */
    drifter_real rg[DRIFTER_QP_ROWS_MAX]; /* dual step of the active rows */
    /* Multipliers (>= 0 for inequalities; after a solve positive at an upper bound, negative
       at a lower one, 0 for an inactive constraint). */
    drifter_real mu[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];
    drifter_real r[DRIFTER_QP_NMAX];      /* dual step of the bound variables (rg: of the rows) */
    drifter_real ax[DRIFTER_QP_MMAX];     /* A x of the rows */
    drifter_real norm[DRIFTER_QP_MMAX];   /* the rows' norms */
    int perm[DRIFTER_QP_NMAX];            /* free variables in the factor's order */
    int pos[DRIFTER_QP_NMAX];             /* position of a variable in perm, -1 when bound */
    int rows[DRIFTER_QP_ROWS_MAX];        /* active rows (constraint indices) */
    int state[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];
    int nf, ng, iterations, status;
    int ax_stale, row_work;             /* ax out of date; multiply-adds of a full A x */
} drifter_qpb;

void drifter_qpb_init(drifter_qpb *w);

/* Hp packed lower triangle of H (n x n, PD), f n, A with row_start / row_len (both NULL:
   m x n row-major), lower/upper n + m, start n + m or NULL. Returns 0 when solved (z written). */
int drifter_qpb_solve(drifter_qpb *w, int n, int m, const drifter_real *Hp, const drifter_real *f,
                      const drifter_real *A, const int *row_start, const int *row_len,
                      const drifter_real *lower, const drifter_real *upper, const int *start,
                      drifter_real *z);

#endif /* DRIFTER_QP_H */
