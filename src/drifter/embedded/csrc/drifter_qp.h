/* drifter_qp: a small dense strictly convex QP, solved by a dual active-set method.
 *
 *     minimize    1/2 z'Hz + f'z
 *     subject to  lower <= [z; A z] <= upper
 *
 * H is n x n, symmetric positive definite, row-major (only its lower triangle is read);
 * A is m x n row-major (may be NULL when m == 0); lower and upper have n + m entries, the
 * first n bounding the variables, the rest the rows of A. A missing side is -INFINITY /
 * INFINITY (any bound at or beyond +-1e30 counts as missing); lower == upper is an
 * equality. The method is that of Goldfarb and Idnani: start at the unconstrained minimum
 * and add the most violated constraint, dropping those whose multipliers would turn
 * negative, so every iterate is optimal for the constraints it has taken in. It ends when
 * no constraint is violated by more than DRIFTER_QP_PRIMAL_TOL (plus the rounding of its
 * bound); the answer is then the exact minimum over the active set: the problem's unique
 * solution, up to constraints violated by less than the tolerance (DAQP's primal_tol,
 * 1e-6 by default, works the same way: set DRIFTER_QP_PRIMAL_TOL to 1e-6 to leave out
 * what DAQP leaves out). No warm start: the answer depends on the data alone.
 *
 * drifter_qp_solve returns 0 when solved (z written) and one of the nonzero codes below
 * otherwise (z untouched): infeasible, iteration limit, bad data (sizes beyond the
 * workspace, NaN or infinite data, lower > upper), or H not positive definite.
 *
 * Sizes (drifter_config.h): DRIFTER_QP_NMAX variables, DRIFTER_QP_MMAX rows. Optional:
 * DRIFTER_QP_ITER_MAX (constraint additions and removals per solve, default 1000) and
 * DRIFTER_QP_PRIMAL_TOL (absolute, default 1e-9; 1e-5 in single precision).
 *
 * No dynamic memory, no global state: everything lives in the caller's drifter_qp. After
 * a solve, lam holds the multipliers in the convention H z + f + [I; A]' lam = 0 (positive
 * at an upper bound, negative at a lower one, 0 for an inactive constraint) and
 * iterations the count of additions and removals. */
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

#define DRIFTER_QP_OK 0
#define DRIFTER_QP_INFEASIBLE 1
#define DRIFTER_QP_ITERATION_LIMIT 2
#define DRIFTER_QP_BAD_DATA 3
#define DRIFTER_QP_NOT_CONVEX 4

/* The workspace (the caller owns it; drifter_qp_init before the first solve). */
typedef struct {
    /* J = L^-T Q, n x n row-major: with H = L L', J'N = [R; 0] for the active normals N. */
    drifter_real J[DRIFTER_QP_NMAX * DRIFTER_QP_NMAX];
    /* R, upper triangular, row-major with row stride DRIFTER_QP_NMAX (columns: active set). */
    drifter_real R[DRIFTER_QP_NMAX * DRIFTER_QP_NMAX];
    drifter_real d[DRIFTER_QP_NMAX];     /* J' n+ of the constraint being added */
    drifter_real step[DRIFTER_QP_NMAX];  /* primal step direction */
    drifter_real r[DRIFTER_QP_NMAX];     /* dual step direction of the active constraints */
    drifter_real u[DRIFTER_QP_NMAX];     /* multipliers of the active constraints (>= 0) */
    drifter_real x[DRIFTER_QP_NMAX];     /* the iterate */
    drifter_real lam[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];  /* multipliers after a solve */
    int active[DRIFTER_QP_NMAX];         /* constraint index of each active column */
    int side[DRIFTER_QP_NMAX];           /* +1: its lower bound, -1: its upper bound */
    int state[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];  /* 0 inactive, +-1 active at lower/upper */
    int q;                               /* active constraints */
    int iterations;                      /* of the last solve */
    int status;                          /* of the last solve */
} drifter_qp;

void drifter_qp_init(drifter_qp *w);

/* H n x n row-major symmetric PD, f n, A m x n row-major (may be NULL when m == 0), lower/upper n + m.
   Returns 0 when solved (z written), nonzero on failure (infeasible, iteration limit, bad data). */
int drifter_qp_solve(drifter_qp *w, int n, int m, const drifter_real *H, const drifter_real *f,
                     const drifter_real *A, const drifter_real *lower, const drifter_real *upper,
                     drifter_real *z);


/* -- drifter_qpb: the same method for many bounds and few rows, warm-started -----------------
 *
 *     minimize 1/2 z'Hz + f'z   subject to   lower <= [z; A z] <= upper
 *
 * the same problem (and the same answer: the unique minimum, up to constraints violated by
 * less than DRIFTER_QP_PRIMAL_TOL), in another form and with other linear algebra, for
 * problems whose variables are mostly at their bounds:
 * - H is packed: the lower triangle row by row, H[i][k] (k <= i) at i (i + 1) / 2 + k;
 * - row i of A holds row_len[i] leading entries (the rest of the row is zero) and starts at
 *   A + row_start[i]; rows may share storage (a row that is a prefix of the row before it
 *   is evaluated from that row's value); row_start and row_len NULL: A is m x n row-major;
 * - variables at a bound are eliminated: the method keeps the Cholesky factor of the Hessian
 *   of the free variables (updated as a variable is bound or freed) and the active rows in
 *   a Schur complement, so a solve with few free variables is cheap;
 * - it starts from a working set (start: n + m entries, +1 at the lower bound, -1 at the upper,
 *   0 not; NULL: none), typically the last solve's, shifted: the guess is made dual feasible
 *   (constraints whose multipliers have the wrong sign leave, one at a time) and the method
 *   of Goldfarb and Idnani goes on from there (a violated variable bound is taken in before
 *   any violated row). The answer does not depend on the guess beyond the tolerance.
 * At most DRIFTER_QP_ROWS_MAX rows (default DRIFTER_QP_NMAX) are active at once; beyond,
 * the solve fails with DRIFTER_QP_WORKSPACE. After a solve, state holds the working set
 * (+1 lower, -1 upper, 2 an equality, 0 inactive; a start for the next solve), mu the
 * multipliers (as drifter_qp's lam) and iterations 1 (the start) plus the additions and removals. */
#ifndef DRIFTER_QP_ROWS_MAX
#define DRIFTER_QP_ROWS_MAX DRIFTER_QP_NMAX
#endif
#define DRIFTER_QP_WORKSPACE 5

#define DRIFTER_QPB_PACKED (DRIFTER_QP_NMAX * (DRIFTER_QP_NMAX + 1) / 2)

typedef struct {
    drifter_real L[DRIFTER_QPB_PACKED];   /* Cholesky factor of H over the free variables, packed */
    drifter_real Y[DRIFTER_QP_ROWS_MAX * DRIFTER_QP_NMAX];  /* L^-1 (active row normals), by row */
    drifter_real S[DRIFTER_QP_ROWS_MAX * (DRIFTER_QP_ROWS_MAX + 1) / 2];  /* chol(Y'Y), packed */
    drifter_real x[DRIFTER_QP_NMAX];      /* the iterate */
    drifter_real s[DRIFTER_QP_NMAX];      /* primal step */
    drifter_real v[DRIFTER_QP_NMAX];      /* L^-1 of the constraint being added (free part) */
    drifter_real u[DRIFTER_QP_NMAX];      /* scratch of the free variables */
    drifter_real rg[DRIFTER_QP_ROWS_MAX]; /* dual step of the active rows */
    /* Multipliers (>= 0 for inequalities; after a solve, as drifter_qp's lam: positive at an
       upper bound, negative at a lower one, 0 for an inactive constraint). */
    drifter_real mu[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];
    drifter_real r[DRIFTER_QP_NMAX + DRIFTER_QP_MMAX];    /* dual step of the active constraints */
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
