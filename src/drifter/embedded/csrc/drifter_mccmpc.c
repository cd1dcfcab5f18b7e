/* drifter_mccmpc: the MCCMPC controller, a port of drifter.controllers.mccmpc.MCCMPC with the
 * base class's step wrapper (drifter.controllers.base.Controller.step) and failure policy.
 *
 * The formulas follow the Python in the same order of operations: the Jacobian of eq. (15) at
 * u* = (x3, x3) (drifter.model.jacobian), the closed-form ZOH of each branch
 * (drifter.model.discretize_chain, with a series exponential where the Python takes
 * scipy.linalg.expm), the output rows C A^i by doubling (drifter.controllers.incremental
 * .output_rows), the condensed cost (CondensedCost) and the move QP (MoveQP). */
#include "drifter_mccmpc.h"
#include "drifter_physics.h"

#define NP DRIFTER_MCCMPC_NP
#define NC DRIFTER_MCCMPC_NC
#define S DRIFTER_MCCMPC_S
/* H[j][k] (k <= j) of the packed lower triangle. */
#define HP(j, k) ((j) * ((j) + 1) / 2 + (k))

/* Valve rate f(d) [unit/s] of the controller's drifter (drifter.physics.valve_rate). */
static drifter_real valve_rate(drifter_real depth) {
    return drifter_valve_rate(depth, DR(DRIFTER_MCCMPC_K_PQ), DR(DRIFTER_MCCMPC_K_DP),
                              DR(DRIFTER_MCCMPC_DP0));
}

/* d(k v^2 S(v))/dv (drifter.physics.drag_sigmoid_slope). */
static drifter_real drag_sigmoid_slope(drifter_real v) {
    drifter_real s = DR_TANH(DR(0.5) * DR(DRIFTER_MCCMPC_KS) * v);
    return DR(DRIFTER_MCCMPC_K)
           * (DR(2.0) * v * s + v * v * DR(0.5) * DR(DRIFTER_MCCMPC_KS) * (DR(1.0) - s * s));
}

/* (exp(z) - 1 - z) T^2 / z^2, by its series for |z| < 0.1 (drifter.model._phi2). */
static drifter_real phi2(drifter_real z, drifter_real T) {
    if (DR_FABS(z) < DR(0.1)) {
        drifter_real term = DR(0.5);
        drifter_real total = DR(0.5);
        int n;
        for (n = 3; n < 11; ++n) {
            term *= z / (drifter_real)n;
            total += term;
        }
        return total * T * T;
    }
    return (DR_EXPM1(z) - z) / (z * z) * T * T;
}

/* (Not const: C99 does not convert drifter_real (*)[S] to a pointer to const arrays.) */
static void mat4_mul(drifter_real X[S][S], drifter_real Y[S][S], drifter_real out[S][S]) {
    int i, j, k;
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            drifter_real sum = DR(0.0);
            for (k = 0; k < S; ++k) {
                sum += X[i][k] * Y[k][j];
            }
            out[i][j] = sum;
        }
    }
}

/* exp(M) of a 4 x 4 matrix by scaling and squaring of its Taylor series (in place). Where the
 * Python calls scipy.linalg.expm (a chain whose poles nearly meet: (a + g) dt < 1, not met by
 * the default drifter at dt = 1 s); the two agree to rounding (about 1e-15). */
static void expm4(drifter_real M[S][S]) {
    drifter_real X[S][S], E[S][S], T[S][S];
    drifter_real norm = DR(0.0);
    int i, j, n, squarings = 0;
    for (j = 0; j < S; ++j) {
        drifter_real col = DR(0.0);
        for (i = 0; i < S; ++i) {
            col += DR_FABS(M[i][j]);
        }
        norm = col > norm ? col : norm;
    }
    while (norm > DR(0.5) && squarings < 64) {
        norm *= DR(0.5);
        ++squarings;
    }
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            drifter_real scaled = M[i][j];
            for (n = 0; n < squarings; ++n) {
                scaled *= DR(0.5);
            }
            X[i][j] = scaled;
        }
    }
    /* Horner: E = I + X/1 (I + X/2 (I + ... X/18)); truncation below 1e-22 at |X| <= 0.5. */
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            E[i][j] = i == j ? DR(1.0) : DR(0.0);
        }
    }
    for (n = 18; n >= 1; --n) {
        mat4_mul(X, E, T);
        for (i = 0; i < S; ++i) {
            for (j = 0; j < S; ++j) {
                E[i][j] = (i == j ? DR(1.0) : DR(0.0)) + T[i][j] / (drifter_real)n;
            }
        }
    }
    for (n = 0; n < squarings; ++n) {
        mat4_mul(E, E, T);
        for (i = 0; i < S; ++i) {
            for (j = 0; j < S; ++j) {
                E[i][j] = T[i][j];
            }
        }
    }
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            M[i][j] = E[i][j];
        }
    }
}

/* The terms of the closed-form ZOH that depend on the drag pole a only, the same for the three
 * branches (computed once a step): phi1(a T), exp(a T), phi2(a T). */
typedef struct {
    drifter_real p1a, ea, p2a;
} drifter_pole_terms;

static void pole_terms(drifter_real a, drifter_real T, drifter_pole_terms *t) {
    drifter_real z = a * T;
    /* phi1 (int_0^T exp(a s) ds, drifter.model._phi1) and phi2 share one expm1(a T). */
    drifter_real em = DR_EXPM1(z);
    t->p1a = z == DR(0.0) ? T : em / z * T;
    t->ea = DR_EXP(z);
    if (DR_FABS(z) < DR(0.1)) {
        t->p2a = phi2(z, T);
    } else {
        t->p2a = (em - z) / (z * z) * T * T;
    }
}

/* Exact ZOH of d' = v, v' = a v + b u, u' = -g (u - w) (drifter.model.discretize_chain),
 * written into the augmented model of eq. (18): A (4 x 4), B (4). pt: pole_terms(a, dt). */
static void discretize_chain(drifter_real a, drifter_real b, drifter_real g, drifter_real dt,
                             const drifter_pole_terms *pt, drifter_real A[S][S], drifter_real B[S]) {
    drifter_real T = dt;
    int i, j;
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            A[i][j] = DR(0.0);
        }
    }
    if ((a + g) * T < DR(1.0)) {
        drifter_real M[S][S] = {{DR(0.0)}};
        M[0][1] = DR(1.0) * dt;
        M[1][1] = a * dt;
        M[1][2] = b * dt;
        M[2][2] = -g * dt;
        M[2][3] = g * dt;
        expm4(M);
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                A[i][j] = M[i][j];
            }
            B[i] = M[i][3];
        }
    } else {
        drifter_real s = a + g;
        drifter_real eg = DR_EXP(-g * T);
        drifter_real p1a = pt->p1a;
        drifter_real ea = pt->ea;
        drifter_real h = ea * -DR_EXPM1(-s * T) / s;
        /* phi1(-g T, T) and B[2] share one expm1(-g T). */
        drifter_real zg = -g * T;
        drifter_real emg = DR_EXPM1(zg);
        drifter_real H = (p1a - (zg == DR(0.0) ? T : emg / zg * T)) / s;
        A[0][0] = DR(1.0);
        A[0][1] = p1a;
        A[0][2] = b * H;
        A[1][1] = ea;
        A[1][2] = b * h;
        A[2][2] = eg;
        B[0] = b * (pt->p2a - H);
        B[1] = b * (p1a - h);
        B[2] = -emg;
    }
    /* The output row accumulates depth increments (drifter.controllers.incremental.augment). */
    for (j = 0; j < 3; ++j) {
        A[3][j] = A[0][j];
    }
    A[3][3] = DR(1.0);
    B[3] = B[0];
}

/* Where a power of the augmented A (discretize_chain) can be nonzero: rows 1 and 2 start with
 * zeros and column 3 is e4, in every power (the products and sums of exact zeros stay zero). */
static const unsigned char chain_nonzero[S][S] = {{1, 1, 1, 0}, {0, 1, 1, 0}, {0, 0, 1, 0}, {1, 1, 1, 1}};

/* out = X Y for X, Y powers of the augmented A: mat4_mul without the products of the zeros,
 * which leaves each sum as mat4_mul adds it (but for the sign of a zero). */
static void chain_mul(drifter_real X[S][S], drifter_real Y[S][S], drifter_real out[S][S]) {
    int i, j, k;
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            drifter_real sum = DR(0.0);
            for (k = 0; k < S; ++k) {
                if (chain_nonzero[i][k] && chain_nonzero[k][j]) {
                    sum += X[i][k] * Y[k][j];
                }
            }
            out[i][j] = sum;
        }
    }
}

/* c->K[i] = C A^i, i = 0..c->np, C = [0 0 0 1], by doubling as output_rows does: rows L..2L-1
 * are rows 0..L-1 times A^L. */
static void output_rows(drifter_controller *c, drifter_real A[S][S]) {
    drifter_real P[S][S], Q[S][S];
    int len = 1, i, j;
    for (i = 0; i < S; ++i) {
        for (j = 0; j < S; ++j) {
            P[i][j] = A[i][j];
        }
        c->K[0][i] = i == S - 1 ? DR(1.0) : DR(0.0);
    }
    while (len < c->np + 1) {
        int end = 2 * len < c->np + 1 ? 2 * len : c->np + 1;
        /* A^L keeps A's zeros (rows 1, 2 start with zeros, column 3 is e4) and its ones (P[0][0],
         * P[3][3]), so every row of K ends in 1: K P skips the products of the zeros and the
         * ones, which leaves every sum as it was (but for the sign of a zero). */
        for (i = len; i < end; ++i) {
            const drifter_real *Kr = c->K[i - len];
            c->K[i][0] = Kr[0] + P[3][0];
            c->K[i][1] = (Kr[0] * P[0][1] + Kr[1] * P[1][1]) + P[3][1];
            c->K[i][2] = ((Kr[0] * P[0][2] + Kr[1] * P[1][2]) + Kr[2] * P[2][2]) + P[3][2];
            c->K[i][3] = Kr[3];
        }
        len = end;
        if (len < c->np + 1) {
            chain_mul(P, P, Q);
            for (i = 0; i < S; ++i) {
                for (j = 0; j < S; ++j) {
                    P[i][j] = Q[i][j];
                }
            }
        }
    }
}

/* MCCMPC.horizon: toward a deeper setpoint (a descent) the pump's braking time, factor Np f(r) /
 * k_p samples within [NC, NP]; NP otherwise. */
static int horizon(const drifter_real x[3], drifter_real r) {
    const drifter_real factor = DR(DRIFTER_MCCMPC_DESCENT_FACTOR);
    drifter_real samples;
    if (!(factor > DR(0.0) && r > x[0])) {
        return NP;
    }
    samples = DR_CEIL(factor * DR(NP) * valve_rate(r) / DR(DRIFTER_MCCMPC_K_P));
    return samples < DR(NC) ? NC : (samples > DR(NP) ? NP : (int)samples);
}

/* The step's problem (MCCMPC._branch_problem): e0, the valve's and pump's impulse responses,
 * the move bounds and the move weight, from the clamped state x and the memory. */
static void form_problem(drifter_controller *c, const drifter_real x[3], drifter_real r) {
    const drifter_real dt = DR(DRIFTER_MCCMPC_DT);
    const drifter_real ks = DR(DRIFTER_MCCMPC_KS);
    drifter_real A[S][S], B[S], xi[S];
    drifter_real a, b, t_v, t_p, g_v, g_p, keep, reach, scale;
    drifter_real gains[3];
    drifter_pole_terms pt;
    int branch, i, k;
    for (k = 0; k < 3; ++k) {
        xi[k] = c->has_prev ? x[k] - c->x_prev[k] : DR(0.0);
    }
    xi[3] = x[0];
    c->np = horizon(x, r);
    /* Jacobian at u* = (x3, x3): both sigmoids at 0 (drifter.model.jacobian). */
    a = -drag_sigmoid_slope(x[1]) / DR(DRIFTER_MCCMPC_M);
    b = DR(DRIFTER_MCCMPC_K_UF) / DR(DRIFTER_MCCMPC_M);
    t_v = DR_TANH(DR(0.5) * ks * (x[2] - x[2]));
    t_p = DR_TANH(DR(0.5) * ks * (x[2] - x[2]));
    g_v = DR(0.5) * ks * (DR(1.0) - t_v * t_v) * valve_rate(x[0]);
    g_p = DR(0.5) * ks * (DR(1.0) - t_p * t_p) * DR(DRIFTER_MCCMPC_K_P);
    gains[0] = g_v + g_p; /* idle: the free response */
    gains[1] = g_v;       /* valve branch */
    gains[2] = g_p;       /* pump branch */
    pole_terms(a, dt, &pt);
    for (branch = 0; branch < 3; ++branch) {
        discretize_chain(a, b, gains[branch], dt, &pt, A, B);
        output_rows(c, A);
        /* Every row of K ends in 1 (output_rows): its product is the other factor itself. */
        if (branch == 0) {
            for (i = 0; i < c->np; ++i) {
                drifter_real y = DR(0.0);
                for (k = 0; k < S - 1; ++k) {
                    y += c->K[i + 1][k] * xi[k];
                }
                c->e0[i] = r - (y + xi[S - 1]);
            }
        } else {
            for (i = 0; i < c->np; ++i) {
                drifter_real y = DR(0.0);
                for (k = 0; k < S - 1; ++k) {
                    y += c->K[i][k] * B[k];
                }
                c->h[branch - 1][i] = y + B[S - 1];
            }
        }
    }
    keep = DR(1.0) - DR(DRIFTER_MCCMPC_RATE_MARGIN);
    /* The valve is slowest at the shallowest depth the drifter can reach within the sample. */
    reach = x[0] - DR_FABS(x[1]) * dt;
    c->rate_up = keep * valve_rate(reach > DR(0.0) ? reach : DR(0.0)) * dt;
    c->rate_down = keep * DR(DRIFTER_MCCMPC_K_P) * dt;
    scale = DR(DRIFTER_MCCMPC_K_P) * dt; /* drifter.controllers.incremental.move_scale */
    c->weight = DR(DRIFTER_MCCMPC_R) / (scale * scale);
    /* MCCMPC._lightest: in an ascent, no lighter than the valve's braking envelope. */
    c->lightest = DR(DRIFTER_MCCMPC_U_MIN);
    if (DR(DRIFTER_MCCMPC_ASCENT_ENVELOPE) > DR(0.0) && x[0] - r > DR(DRIFTER_MCCMPC_ENVELOPE_FROM)) {
        drifter_real valve = keep * valve_rate(r);
        drifter_real net = DR_POW(DR(2.0) * (x[0] - r) * valve
                                  * DR_SQRT(DR(DRIFTER_MCCMPC_K) / DR(DRIFTER_MCCMPC_K_UF)), DR(2.0) / DR(3.0));
        drifter_real bound = DR(DRIFTER_MCCMPC_NEUTRAL_OFFSET) - DR(DRIFTER_MCCMPC_ASCENT_ENVELOPE) * net;
        bound = x[2] < bound ? x[2] : bound;
        c->lightest = c->lightest > bound ? c->lightest : bound;
    }
}

/* The QP of case a (pump moves, which = 0) or b (valve moves, which = 1): CondensedCost.build of
 * Phi (Toeplitz in the branch's impulse response) and e0, and MoveQP's bounds. ee is e'e (the
 * step's, the same for both cases); returns the cost's constant. */
static drifter_real form_case(drifter_controller *c, int which, drifter_real x3, drifter_real ee) {
    const drifter_real *h = c->h[which == 0 ? 1 : 0];
    drifter_real lo, hi;
    int i, j, d, m;
    /* (Phi' Phi)[j][j - d] = sum over m = 0 .. np - 1 - j of h[m + d] h[m]: on each diagonal d
     * the entries are prefixes of one running sum, added in the same order as one sum per entry. */
    for (d = 0; d < NC; ++d) {
        drifter_real s2 = DR(0.0);
        for (m = 0; m < c->np - d; ++m) {
            s2 += h[m + d] * h[m];
            j = c->np - 1 - m;
            if (j < NC) {
                c->H[HP(j, j - d)] = DR(2.0) * s2;
            }
        }
    }
    for (j = 0; j < NC; ++j) {
        drifter_real sum = DR(0.0);
        c->H[HP(j, j)] += DR(2.0) * c->weight;
        for (i = j; i < c->np; ++i) {
            sum += h[i - j] * c->e0[i];
        }
        c->f[j] = -(DR(2.0) * sum);
    }
    if (which == 0) {
        lo = c->lightest;
        hi = x3;
    } else {
        lo = x3;
        hi = DR(DRIFTER_MCCMPC_U_MAX);
    }
    for (i = 0; i < NC; ++i) {
        c->lower[i] = -c->rate_down;
        c->upper[i] = c->rate_up;
        c->lower[NC + i] = lo - x3;
        c->upper[NC + i] = hi - x3;
    }
    return ee + DR(0.0);
}

/* Whether z is an answer: finite. (DenseQP also checks the bounds, to 1e-5 relative, for any
 * backend; drifter_qpb meets them to DRIFTER_QP_PRIMAL_TOL (1 + |bound|) by construction, which
 * is tighter in double and, in single, all that float can hold.) */
static int answer_ok(const drifter_controller *c) {
    int i;
    for (i = 0; i < NC; ++i) {
        if (!DR_ISFINITE(c->z[i])) {
            return 0;
        }
    }
    return 1;
}

/* 0.5 z'Hz + f'z + const (CondensedCost.cost). */
static drifter_real case_cost(drifter_controller *c, drifter_real constant) {
    drifter_real quad = DR(0.0), lin = DR(0.0);
    int j, k;
    for (k = 0; k < NC; ++k) {
        drifter_real w = DR(0.0);
        for (j = 0; j < NC; ++j) {
            w += (DR(0.5) * c->z[j]) * c->H[j >= k ? HP(j, k) : HP(k, j)];
        }
        c->work[k] = w;
    }
    for (k = 0; k < NC; ++k) {
        quad += c->work[k] * c->z[k];
        lin += c->f[k] * c->z[k];
    }
    return quad + lin + constant;
}

/* The failure policy (Controller.solver_failed): count, hold the actuator. */
static drifter_real solver_failed(drifter_controller *c, const drifter_real x[3]) {
    c->failures += 1;
    return x[2];
}

/* MCCMPC._step on a validated, clamped state. */
static drifter_real mccmpc_step(drifter_controller *c, const drifter_real x[3], drifter_real r) {
    const drifter_real x3 = x[2];
    drifter_real first[2] = {DR(0.0), DR(0.0)};
    drifter_real ee = DR(0.0), u_c, v;
    int failed = 0, which, i, best;
    form_problem(c, x, r);
    for (i = 0; i < c->np; ++i) {
        ee += c->e0[i] * c->e0[i];
    }
    c->cost[2] = ee + c->weight * DR(0.0); /* case c: no move on either channel */
    for (which = 0; which < 2; ++which) {
        drifter_real constant = form_case(c, which, x3, ee);
        /* Each case from its own last working set, as MoveQP warm-starts from its last solution. */
        int status = drifter_qpb_solve(&c->qp, NC, NC, c->H, c->f, c->ones, c->row_start, c->row_len,
                                       c->lower, c->upper, c->warm[which] ? c->start[which] : 0, c->z);
        if (status != 0 || !answer_ok(c)) {
            failed = 1;
            c->warm[which] = 0;
            c->cost[which] = DR_INF;
            continue;
        }
        for (i = 0; i < 2 * NC; ++i) {
            c->start[which][i] = c->qp.state[i];
        }
        c->warm[which] = 1;
        first[which] = c->z[0];
        c->cost[which] = case_cost(c, constant);
    }
    for (i = 0; i < 3; ++i) {
        c->x_prev[i] = x[i];
    }
    c->has_prev = 1;
    if (failed) {
        c->last_case = 2;
        return solver_failed(c, x);
    }
    /* The least cost; ties go to a, b, c in the paper's order (Python's min). */
    best = 0;
    if (c->cost[1] < c->cost[best]) {
        best = 1;
    }
    if (c->cost[2] < c->cost[best]) {
        best = 2;
    }
    if (best == 0) {
        v = x3 + first[0];
        u_c = x3 < v ? x3 : v; /* the pump only lowers u */
    } else if (best == 1) {
        v = x3 + first[1];
        u_c = x3 > v ? x3 : v; /* the valve only raises u */
    } else {
        u_c = x3;
    }
    if (best != 2 && DR_FABS(u_c - x3) < DR(DRIFTER_MCCMPC_MIN_MOVE)) {
        best = 2;
        u_c = x3;
    }
    c->last_case = best;
    return u_c;
}

void drifter_controller_init(drifter_controller *c) {
    int i, j;
    drifter_qpb_init(&c->qp);
    for (i = 0; i < 3; ++i) {
        c->x_prev[i] = DR(0.0);
    }
    c->has_prev = 0;
    c->np = NP;
    c->failures = 0;
    for (i = 0; i < NC; ++i) {
        c->ones[i] = DR(1.0);
        c->row_start[i] = 0;
        c->row_len[i] = i + 1;
        c->f[i] = c->z[i] = c->work[i] = DR(0.0);
    }
    for (i = 0; i < NC * (NC + 1) / 2; ++i) {
        c->H[i] = DR(0.0);
    }
    for (j = 0; j < 2; ++j) {
        c->warm[j] = 0;
        for (i = 0; i < 2 * NC; ++i) {
            c->start[j][i] = 0;
        }
    }
    c->rate_up = c->rate_down = c->weight = DR(0.0);
    c->lightest = DR(DRIFTER_MCCMPC_U_MIN);
    for (i = 0; i < 3; ++i) {
        c->cost[i] = DR(0.0);
    }
    c->last_case = 2;
}

drifter_real drifter_controller_step(drifter_controller *c, drifter_real t, const drifter_real x_in[3],
                                     drifter_real r) {
    const drifter_real u_min = DR(DRIFTER_MCCMPC_U_MIN), u_max = DR(DRIFTER_MCCMPC_U_MAX);
    drifter_real x[3], u_c;
    if (!(DR_ISFINITE(x_in[0]) && DR_ISFINITE(x_in[1]) && DR_ISFINITE(x_in[2]) && DR_ISFINITE(t)
          && DR_ISFINITE(r) && r >= DR(0.0) && r <= DR(DRIFTER_MCCMPC_MAX_DEPTH))) {
        /* What Controller.step refuses (a ValueError there): hold the actuator reading within
         * the end stops (the neutral point if it is not finite), count it, keep the memory. */
        c->failures += 1;
        if (!DR_ISFINITE(x_in[2])) {
            return DR(0.0);
        }
        return x_in[2] < u_min ? u_min : (x_in[2] > u_max ? u_max : x_in[2]);
    }
    /* Readings, not commands: above the surface is the surface, beyond an end stop the stop. */
    x[0] = DR(0.0) > x_in[0] ? DR(0.0) : x_in[0];
    x[1] = x_in[1];
    x[2] = u_min > x_in[2] ? u_min : x_in[2];
    x[2] = u_max < x[2] ? u_max : x[2];
    u_c = mccmpc_step(c, x, r);
    if (!DR_ISFINITE(u_c)) {
        u_c = solver_failed(c, x);
    }
    u_c = u_min > u_c ? u_min : u_c;
    return u_max < u_c ? u_max : u_c;
}

int drifter_controller_changed(const drifter_controller *c) {
    (void)c; /* MCCMPC has no `changed`: every target is a new one */
    return 1;
}

void drifter_controller_restart(drifter_controller *c) {
    /* MCCMPC.restart drops the QPs' warm starts. */
    c->warm[0] = c->warm[1] = 0;
}

void drifter_controller_reframe(drifter_controller *c, drifter_real shift) {
    (void)c;
    (void)shift;
}

int drifter_controller_failures(const drifter_controller *c) { return c->failures; }
