/* drifter_rate_mpc: rate-mpc, ported from drifter.controllers.rate_mpc, rate_model,
 * rate_learning and base.Controller, formula by formula (the same branches and, where
 * rounding could tip a decision, the same order of operations). See the header. */
#include "drifter_rate_mpc.h"
#include "drifter_physics.h"

#define N DRIFTER_RATE_MPC_N
#define NZ DRIFTER_RATE_MPC_NZ
#define NC DRIFTER_RATE_MPC_NC
/* Overshoot row j starts at ROW(j); G[j][k] (k <= j) is its entry 1 + k. */
#define ROW(j) ((j) * ((j) + 3) / 2)
/* The end-stop rows' shared storage. */
#define END_ROW (N * (N + 3) / 2)
/* H[i][k] (k <= i) of the packed lower triangle. */
#define HP(i, k) ((i) * ((i) + 1) / 2 + (k))
#define PUMP 0
#define VALVE 1

/* -- physics (drifter.physics) ------------------------------------------------------- */

/* valve_rate(depth, k_pq, k_dp, dp0) with the drifter's k_dp, dp0 (k_pq: the model's or a learned one). */
static drifter_real rm_valve_rate(drifter_real depth, drifter_real k_pq)
{
    return drifter_valve_rate(depth, k_pq, DR(DRIFTER_RATE_MPC_K_DP), DR(DRIFTER_RATE_MPC_DP0));
}

static drifter_real rm_clip(drifter_real v, drifter_real lo, drifter_real hi)
{
    drifter_real m = v > lo ? v : lo;
    return m < hi ? m : hi;
}

/* -- the prediction model (rate_model) ------------------------------------------------- */

/* exp(-a x) and its iterated integrals psi0, chi0, chi1 at x (rate_model._kernels). The
   powers are products (their terms are below 1e-9 of the sums they enter) and E is
   1 + expm1(-a x) (within an ulp of exp): one exponential a kernel. */
static void rm_kernels(drifter_real a, drifter_real x, drifter_real *E, drifter_real *psi0,
                       drifter_real *chi0, drifter_real *chi1)
{
    drifter_real ax = a * x, em1;
    if (x == DR(0.0)) { /* exactly what the series give at 0 */
        *E = DR(1.0);
        *psi0 = *chi0 = *chi1 = DR(0.0);
        return;
    }
    em1 = DR_EXPM1(-ax);
    *E = DR(1.0) + em1;
    if (ax < DR(1e-3)) {
        drifter_real ax3 = ax * ax * ax;
        *psi0 = x * (DR(1.0) - ax / DR(2.0) + ax * ax / DR(6.0) - ax3 / DR(24.0));
        *chi0 = x * x * (DR(0.5) - ax / DR(6.0) + ax * ax / DR(24.0) - ax3 / DR(120.0));
        *chi1 = x * x * x * (DR(1.0) / DR(6.0) - ax / DR(24.0) + ax * ax / DR(120.0) - ax3 / DR(720.0));
    } else {
        *psi0 = -em1 / a;
        *chi0 = (x - *psi0) / a;
        *chi1 = (DR(0.5) * x * x - *chi0) / a;
    }
}

/* np.interp(v, tn, fp) for the node times tn (increasing), as NumPy computes it; *j is
   where the search starts (the calls come with v increasing). */
static drifter_real rm_interp(const drifter_real *tn, const drifter_real *fp, drifter_real v, int *at)
{
    int j = *at;
    if (v > tn[N - 1])
        return fp[N - 1];
    if (v < tn[0])
        return fp[0];
    for (; j < N - 1 && !(tn[j + 1] > v); ++j) {
    }
    *at = j;
    if (j == N - 1 || tn[j] == v)
        return fp[j];
    return (fp[j + 1] - fp[j]) / (tn[j + 1] - tn[j]) * (v - tn[j]) + fp[j];
}

/* predict(x, v_lin, w_lin, up_rate, model, h) and the cost's sums over the horizon.
 *
 * The prediction is d = d_c + G w, v = v_c + V w, by the recursion over the intervals that
 * the closed form condenses (no exponential per pair of samples): over interval l the state
 * (d, v, u) moves by Phi_l = [[1, psi0, beta chi0], [0, E, beta psi0], [0, 0, 1]] and w_l adds
 * b_l = (beta sd, beta sv, h) at its end. Into the overshoot rows go the rows of G and into
 * H and f (z = [s, w]) the sums HG[i][k] = sum_j q_j G[j][i] G[j][k] (q_j = q h_j / dt) and
 * F_i = sum_j q_j (d_c[j] - r) G[j][i], by the adjoint recursion rather than as sums over j:
 * with T_{j,i} = e1' Phi_j .. Phi_i, P_i = sum_{j>=i} q_j T_{j,i}' T_{j,i} and p_i likewise,
 * HG[i][k] = y_i . (state at node i from w_k) for k < i, y_i = q_i G_ii T_ii + (P_{i+1} b_i)' Phi_i,
 * and HG[i][i] = q_i G_ii^2 + b_i' P_{i+1} b_i: O(N^2) instead of O(N^3). */
static void rm_predict(drifter_controller *c, const drifter_real x[3], const drifter_real *up_rate, drifter_real r)
{
    drifter_real beta = c->beta, d0 = x[0], v0 = x[1], u0 = x[2], sum = DR(0.0), vs_c = v0;
    drifter_real *vs = c->work.pre.vrow; /* V's row of the velocity at the start of interval j */
    drifter_real P[9], p[3];
    int i, j, k, a, b2;
    /* The intervals: kernels, forcing, d_c and v_c. */
    for (j = 0; j < N; ++j) {
        drifter_real h = c->h[j], wl = c->work.pre.w_lin[j], vl = c->work.pre.v_lin[j];
        drifter_real unused, chi1_h, rate, tau, rest;
        drifter_real alpha, cdrag, chi0, g, psi_rest, chi_rest, chi0_tau, chi1_tau, inv_tau, ramp_v;
        drifter_real ramp_d, sd, Fv, Fd, av, inc;
        alpha = DR(2.0) * c->kappa * DR_FABS(vl);
        cdrag = c->kappa * vl * DR_FABS(vl);
        rm_kernels(alpha, h, &c->E[j], &c->psi0[j], &chi0, &chi1_h);
        /* actuator_forcing: the device at full rate for tau, then holding (a rate at zero or
           at a bound, the usual case, reuses the interval's kernel). */
        rate = wl > DR(0.0) ? up_rate[j] : c->pump_rate;
        tau = rm_clip(DR_FABS(wl) * h / (rate > DR(1e-12) ? rate : DR(1e-12)), DR(0.0), h);
        rest = h - tau;
        if (rest == h) {
            g = c->E[j];
            psi_rest = c->psi0[j];
            chi_rest = chi0;
        } else {
            rm_kernels(alpha, rest, &g, &psi_rest, &chi_rest, &unused);
        }
        if (tau == h) {
            chi0_tau = chi0;
            chi1_tau = chi1_h;
        } else {
            rm_kernels(alpha, tau, &unused, &unused, &chi0_tau, &chi1_tau);
        }
        inv_tau = tau > DR(0.0) ? DR(1.0) / tau : DR(0.0);
        ramp_v = g * chi0_tau * inv_tau;
        ramp_d = (psi_rest * DR(0.5) * tau * tau + g * chi1_tau) * inv_tau;
        c->sv[j] = h * psi_rest;
        sd = h * chi_rest;
        c->work.pre.sd[j] = sd;
        c->work.pre.chi0[j] = chi0;
        Fv = wl * (h * ramp_v + c->sv[j]);
        Fd = wl * (h * ramp_d + sd);
        av = c->psi0[j] * (beta * u0 + cdrag) + beta * (Fv - c->sv[j] * wl);
        /* Depth over interval j from the velocity at its start (v0, then v_1 ..). */
        inc = c->psi0[j] * vs_c + chi0 * (beta * u0 + cdrag) + beta * (Fd - sd * wl);
        sum += inc;
        c->d_c[j] = d0 + sum;
        vs_c = c->E[j] * vs_c + av;
        c->v_c[j] = vs_c;
    }
    /* The adjoint recursion, backwards: y_i, HG[i][i] and F_i. */
    for (a = 0; a < 9; ++a)
        P[a] = DR(0.0);
    p[0] = p[1] = p[2] = DR(0.0);
    for (i = N - 1; i >= 0; --i) {
        drifter_real qi = DR(DRIFTER_RATE_MPC_Q) * (c->h[i] / DR(DRIFTER_RATE_MPC_DT));
        drifter_real Phi[9], T[3], bv[3], Pb[3], M[9], gii = beta * c->work.pre.sd[i], ei = c->d_c[i] - r;
        drifter_real diag, fi;
        Phi[0] = DR(1.0), Phi[1] = c->psi0[i], Phi[2] = beta * c->work.pre.chi0[i];
        Phi[3] = DR(0.0), Phi[4] = c->E[i], Phi[5] = beta * c->psi0[i];
        Phi[6] = DR(0.0), Phi[7] = DR(0.0), Phi[8] = DR(1.0);
        T[0] = Phi[0], T[1] = Phi[1], T[2] = Phi[2];
        bv[0] = gii, bv[1] = beta * c->sv[i], bv[2] = c->h[i];
        diag = qi * gii * gii;
        fi = qi * ei * gii;
        for (a = 0; a < 3; ++a) {
            Pb[a] = P[3 * a] * bv[0] + P[3 * a + 1] * bv[1] + P[3 * a + 2] * bv[2];
            diag += bv[a] * Pb[a];
            fi += p[a] * bv[a];
        }
        for (a = 0; a < 3; ++a)
            c->work.pre.y[3 * i + a] = qi * gii * T[a] + (Pb[0] * Phi[a] + Pb[1] * Phi[3 + a] + Pb[2] * Phi[6 + a]);
        c->H[HP(1 + i, 1 + i)] = diag;
        c->f[1 + i] = fi;
        /* P_i = q_i T'T + Phi' P Phi, p_i = q_i e_i T' + Phi' p. */
        for (a = 0; a < 3; ++a)
            for (b2 = 0; b2 < 3; ++b2)
                M[3 * a + b2] = P[3 * a] * Phi[b2] + P[3 * a + 1] * Phi[3 + b2] + P[3 * a + 2] * Phi[6 + b2];
        {
            drifter_real pn[3];
            for (a = 0; a < 3; ++a) {
                pn[a] = qi * ei * T[a] + (Phi[a] * p[0] + Phi[3 + a] * p[1] + Phi[6 + a] * p[2]);
                for (b2 = 0; b2 < 3; ++b2)
                    P[3 * a + b2] = qi * T[a] * T[b2]
                                    + (Phi[a] * M[b2] + Phi[3 + a] * M[3 + b2] + Phi[6 + a] * M[6 + b2]);
            }
            p[0] = pn[0], p[1] = pn[1], p[2] = pn[2];
        }
    }
    /* G's and V's rows, forwards, and HG[j][k] = y_j . (G[j-1][k], V[j-1][k], h_k) for k < j. */
    for (k = 0; k < N; ++k)
        vs[k] = DR(0.0);
    for (j = 0; j < N; ++j) {
        drifter_real *dg = c->rows + ROW(j) + 1, *Hj = c->H + HP(1 + j, 1);
        const drifter_real *prev = c->rows + ROW(j - 1) + 1, *yj = c->work.pre.y + 3 * j;
        drifter_real bc = beta * c->work.pre.chi0[j], bp = beta * c->psi0[j];
        for (k = 0; k < j; ++k) {
            Hj[k] = yj[0] * prev[k] + yj[1] * vs[k] + yj[2] * c->h[k];
            dg[k] = prev[k] + (c->psi0[j] * vs[k] + bc * c->h[k]);
        }
        dg[j] = beta * c->work.pre.sd[j];
        for (k = 0; k < j; ++k)
            vs[k] = c->E[j] * vs[k] + bp * c->h[k];
        vs[j] = beta * c->sv[j];
    }
}

/* -- the online estimator (rate_learning.OnlineEstimator) ------------------------------ */

static drifter_real rm_planning_scale(const drifter_rate_estimator *e, int device)
{
    return e->verified[device] ? e->scale[device] : DR(1.0) - DR(DRIFTER_RATE_MPC_RATE_MARGIN);
}

static void rm_estimator_reset(drifter_rate_estimator *e)
{
    e->theta[0] = e->theta[1] = DR(1.0);
    e->P[0] = e->P[3] = DR(1e4);
    e->P[1] = e->P[2] = DR(0.0);
    e->scale[PUMP] = e->scale[VALVE] = DR(1.0);
    e->verified[PUMP] = e->verified[VALVE] = 0;
    e->samples[PUMP] = e->samples[VALVE] = 0;
}

/* model(): the MechanicsModel the prediction uses. */
static void rm_model(drifter_controller *c)
{
    const drifter_rate_estimator *e = &c->est;
    c->beta = DR(DRIFTER_RATE_MPC_K_UF) / DR(DRIFTER_RATE_MPC_M) * e->theta[0];
    c->kappa = DR(DRIFTER_RATE_MPC_K) / DR(DRIFTER_RATE_MPC_M) * e->theta[1];
    c->pump_rate = DR(DRIFTER_RATE_MPC_K_P) * rm_planning_scale(e, PUMP);
    c->valve_scale = rm_planning_scale(e, VALVE);
}

/* Update the device rates from one move; the rate it ran at [unit/s]. */
static drifter_real rm_learn_rate(drifter_rate_estimator *e, drifter_real du, drifter_real asked,
                                  drifter_real depth, drifter_real h)
{
    int device;
    drifter_real model_rate, full;
    if (asked == DR(0.0))
        return DR(1.0);
    device = asked > DR(0.0) ? VALVE : PUMP;
    model_rate = asked > DR(0.0) ? rm_valve_rate(depth, DR(DRIFTER_RATE_MPC_K_PQ)) : DR(DRIFTER_RATE_MPC_K_P);
    if (model_rate <= DR(0.0))
        return DR(1.0);
    full = model_rate * h;
    if (DR_FABS(asked) < (DR(1.0) - DR(1e-3)) * full)
        return model_rate * e->scale[device];
    if (du * asked > DR(0.0)) {  /* the mean of the last RATE_MEMORY full-rate samples */
        drifter_real s = DR(1.0);
        int n;
        if (DR_FABS(asked) - DR_FABS(du) > DR(0.02) * model_rate * h) {
            s = DR_FABS(du) / full;
            s = s > DR(0.5) ? s : DR(0.5);
            s = s < DR(1.0) ? s : DR(1.0);
        }
        n = e->samples[device] + 1;
        n = n < DRIFTER_RATE_MPC_RATE_MEMORY ? n : DRIFTER_RATE_MPC_RATE_MEMORY;
        e->samples[device] = n;
        e->scale[device] += (s - e->scale[device]) / (drifter_real)n;
    }
    e->verified[device] = 1;
    return model_rate * e->scale[device];
}

static void rm_estimator_update(drifter_rate_estimator *e, const drifter_real *xp, drifter_real u_c,
                                const drifter_real *x, drifter_real h)
{
    drifter_real d0 = xp[0], v0 = xp[1], u0 = xp[2], d1 = x[0], v1 = x[1], u1 = x[2];
    drifter_real du = u1 - u0, asked = u_c - u0, rate, tau, int_u, int_vv, phi[2], Pphi[2], gain[2];
    drifter_real lam = DR(DRIFTER_RATE_MPC_FORGETTING), innov;
    int i;
    rate = rm_learn_rate(e, du, asked, DR(0.5) * (d0 + d1), h);
    if (!DRIFTER_RATE_MPC_ADAPT_MECHANICS || d0 <= DR(0.0) || d1 <= DR(0.0))
        return;
    if (rate > DR(0.0)) {
        tau = DR_FABS(du) / rate;
        tau = h < tau ? h : tau;
    } else {
        tau = h;
    }
    int_u = u0 * h + du * (h - DR(0.5) * tau);
    int_vv = DR(0.5) * h * (v0 * DR_FABS(v0) + v1 * DR_FABS(v1));
    phi[0] = DR(DRIFTER_RATE_MPC_K_UF) / DR(DRIFTER_RATE_MPC_M) * int_u;
    phi[1] = -(DR(DRIFTER_RATE_MPC_K) / DR(DRIFTER_RATE_MPC_M)) * int_vv;
    if (phi[0] * phi[0] + phi[1] * phi[1] < DR(1e-10))
        return;
    Pphi[0] = e->P[0] * phi[0] + e->P[1] * phi[1];
    Pphi[1] = e->P[2] * phi[0] + e->P[3] * phi[1];
    innov = lam + (phi[0] * Pphi[0] + phi[1] * Pphi[1]);
    gain[0] = Pphi[0] / innov;
    gain[1] = Pphi[1] / innov;
    innov = (v1 - v0) - (phi[0] * e->theta[0] + phi[1] * e->theta[1]);
    for (i = 0; i < 2; ++i)
        e->theta[i] = rm_clip(e->theta[i] + gain[i] * innov, DR(0.5), DR(2.0));
    e->P[0] = (e->P[0] - gain[0] * Pphi[0]) / lam;
    e->P[1] = (e->P[1] - gain[0] * Pphi[1]) / lam;
    e->P[2] = (e->P[2] - gain[1] * Pphi[0]) / lam;
    e->P[3] = (e->P[3] - gain[1] * Pphi[1]) / lam;
}

/* -- one QP (RateMPC._iterate, _cost, _constraints) -------------------------------------- */

static void rm_drop_warm_start(drifter_controller *c)
{
    int j;
    for (j = 0; j < N; ++j)
        c->w[j] = DR(0.0);
    c->have_pred = 0;
    c->have_start = 0;
}

/* The working set to start the solve from (m rows). The last solve's, moved on by one sample
   when the time moved on: the fine part of each block (rates, rows) by one, the coarse part
   left (a sample is a fifth of a coarse interval; shifting it too, as the Python controller
   shifts DAQP's multipliers, costs a third more iterations). With none, every rate at the
   bound its cost pulls it to (the dives' plans are mostly at full rate). The answer is the
   same from any start. */
static void rm_start(drifter_controller *c, int m, int shifted)
{
    int j, b;
    if (!c->have_start) {
        for (j = 0; j < NZ + m; ++j)
            c->start[j] = j < NZ ? (c->f[j] < DR(0.0) ? -1 : 1) : 0;
        return;
    }
    if (c->start_rows != m)
        for (j = NZ; j < NZ + m; ++j)
            c->start[j] = 0;
    if (!shifted)
        return;
    for (b = 0; b < 1 + m / N; ++b) {
        int *blk = c->start + (b == 0 ? 1 : NZ + (b - 1) * N);
        for (j = 0; j < DRIFTER_RATE_MPC_HORIZON - 1; ++j)
            blk[j] = blk[j + 1];
    }
}

/* One linearisation and solve; 0 when solved (c->w, d_pred, v_pred then the new plan). */
static int rm_iterate(drifter_controller *c, const drifter_real x[3], drifter_real r, drifter_real shift)
{
    drifter_real *v_lin = c->work.pre.v_lin, *w_lin = c->work.pre.w_lin, *hi = c->upper + 1;
    drifter_real qv, qu, rho_slack, allow, reach, u0 = x[2], k_pq = c->valve_scale * DR(DRIFTER_RATE_MPC_K_PQ);
    drifter_real v_prev = x[1], d_prev = x[0], lo = -c->pump_rate, wv;
    int i, j, k, m, ends, at_v = 0, at_d = 0, at_w = 0;
    /* Previous prediction moved on by shift: velocities at the interval midpoints, depths at
       the nodes (valve bounds), the plan in force at each interval's start. */
    for (j = 0; j < N; ++j) {
        drifter_real later = c->tn[j] + shift, start = later - c->h[j], shallow;
        drifter_real v_b = rm_interp(c->tn, c->v_pred, later, &at_v);
        drifter_real d_b = rm_interp(c->tn, c->d_pred, later, &at_d);
        v_lin[j] = DR(0.5) * (v_prev + v_b);
        shallow = d_prev < d_b ? d_prev : d_b;
        hi[j] = rm_valve_rate(shallow > DR(0.0) ? shallow : DR(0.0), k_pq);
        c->lower[1 + j] = lo;
        /* searchsorted(tn, start, "right") */
        for (; at_w < N && c->tn[at_w] <= start; ++at_w) {
        }
        w_lin[j] = rm_clip(c->w[at_w < N - 1 ? at_w : N - 1], lo, hi[j]);
        v_prev = v_b;
        d_prev = d_b;
    }
    rm_predict(c, x, hi, r);
    /* In an ascent the plan brakes on less than the valve's rate after the first interval
       (ascent_margin); the prediction above took the full rate. */
    if (c->dir < DR(0.0))
        for (j = 1; j < N; ++j)
            hi[j] *= DR(1.0) - DR(DRIFTER_RATE_MPC_ASCENT_MARGIN);
    /* Cost: sum_j q (h_j / dt) (d_j - r)^2 + terminal + rho |w|^2 + rho_s (s + s^2), over
       z = [s, w]: H = 2 (G'QG + qv gv gv' + qu h h') + 2 rho I, G'QG and G'Q e from rm_predict. */
    qv = DR(DRIFTER_RATE_MPC_Q_TERMINAL) / (DR(DRIFTER_RATE_MPC_V_SCALE) * DR(DRIFTER_RATE_MPC_V_SCALE));
    qu = DR(DRIFTER_RATE_MPC_Q_TERMINAL) / (DR(DRIFTER_RATE_MPC_U_SCALE) * DR(DRIFTER_RATE_MPC_U_SCALE));
    /* The overshoot's penalty: rho_slack_down in a descent, rho_slack in an ascent. */
    rho_slack = c->dir < DR(0.0) ? DR(DRIFTER_RATE_MPC_RHO_SLACK) : DR(DRIFTER_RATE_MPC_RHO_SLACK_DOWN);
    c->H[HP(0, 0)] = DR(2.0) * rho_slack;
    c->f[0] = rho_slack;
    for (i = 0; i < N; ++i) {
        const drifter_real *gv = c->work.pre.vrow;
        drifter_real *Hi = c->H + HP(1 + i, 0);
        Hi[0] = DR(0.0);
        for (k = 0; k <= i; ++k) {
            drifter_real hik = DR(2.0) * (Hi[1 + k] + qv * (gv[i] * gv[k]) + qu * (c->h[i] * c->h[k]));
            if (i == k)
                hik += DR(2.0) * DR(DRIFTER_RATE_MPC_RHO);
            Hi[1 + k] = hik;
        }
        c->f[1 + i] = DR(2.0) * (c->f[1 + i] + qv * c->v_c[N - 1] * gv[i] + qu * u0 * c->h[i]);
    }
    /* Rows: the one-sided overshoot bound, then the end stops when reachable. */
    allow = DR(DRIFTER_RATE_MPC_OVERSHOOT_ALLOW) * c->step_size;
    if (c->dir * (x[0] - r) > allow)
        allow = c->dir * (x[0] - r);
    for (j = 0; j < N; ++j) {
        drifter_real *row = c->rows + ROW(j);
        row[0] = DR(-1.0);
        for (k = 0; k <= j; ++k)
            row[1 + k] *= c->dir;
        c->lower[NZ + j] = -DR_INF;
        c->upper[NZ + j] = allow - c->dir * (c->d_c[j] - r);
    }
    reach = DR(DRIFTER_RATE_MPC_K_P);
    if (rm_valve_rate(DR(1e4), DR(DRIFTER_RATE_MPC_K_PQ)) > reach)
        reach = rm_valve_rate(DR(1e4), DR(DRIFTER_RATE_MPC_K_PQ));
    reach = c->tn[N - 1] * reach;
    ends = u0 + reach > DR(DRIFTER_RATE_MPC_U_MAX) || u0 - reach < DR(DRIFTER_RATE_MPC_U_MIN);
    m = N;
    if (ends) {
        for (j = 0; j < N; ++j) {
            c->lower[NZ + N + j] = DR(DRIFTER_RATE_MPC_U_MIN) - u0;
            c->upper[NZ + N + j] = DR(DRIFTER_RATE_MPC_U_MAX) - u0;
        }
        m = 2 * N;
    }
    c->lower[0] = DR(0.0);
    c->upper[0] = DR_INF;
    rm_start(c, m, shift != DR(0.0));
    c->qp_status = drifter_qpb_solve(&c->work.qp, NZ, m, c->H, c->f, c->rows, c->row_start, c->row_len, c->lower,
                                     c->upper, c->start, c->z);
    if (c->qp_status != DRIFTER_QP_OK) {
        c->slack = DR_NAN;
        return 1;
    }
    for (j = 0; j < NZ + m; ++j)
        c->start[j] = c->work.qp.state[j];
    c->have_start = 1;
    c->start_rows = m;
    c->slack = c->z[0];
    for (j = 0; j < N; ++j)
        c->w[j] = rm_clip(c->z[1 + j], lo, hi[j]);
    /* The new plan's prediction (the next step's linearisation): d = d_c + G w (G = dir
       row), v = v_c + V w by V's recursion. */
    wv = DR(0.0);
    for (j = 0; j < N; ++j) {
        const drifter_real *row = c->rows + ROW(j) + 1;
        drifter_real dd = DR(0.0), hw = DR(0.0);
        for (k = 0; k <= j; ++k)
            dd += c->dir * row[k] * c->w[k];
        for (k = 0; k < j; ++k)
            hw += c->h[k] * c->w[k];
        wv = c->E[j] * wv + (c->beta * c->psi0[j] * hw + c->beta * c->sv[j] * c->w[j]);
        c->d_pred[j] = c->d_c[j] + dd;
        c->v_pred[j] = c->v_c[j] + wv;
    }
    return 0;
}

/* plan(x, r): 0 when solved (the rates in c->w). */
static int rm_plan(drifter_controller *c, const drifter_real x[3], drifter_real r)
{
    int i, passes = 1;
    drifter_real shift = DR(DRIFTER_RATE_MPC_DT);
    if (!c->have_pred) {
        /* Cold start: linearise at the measured state, a few passes on this step. */
        for (i = 0; i < N; ++i) {
            c->v_pred[i] = x[1];
            c->d_pred[i] = x[0];
        }
        c->have_pred = 1;
        passes = DRIFTER_RATE_MPC_COLD_ITERATIONS;
        shift = DR(0.0);
    }
    for (i = 0; i < passes; ++i)
        if (rm_iterate(c, x, r, i == 0 ? shift : DR(0.0)))
            return 1;
    return 0;
}

/* _probe: a full-rate move of a device not yet verified is issued at its model rate. */
static drifter_real rm_probe(const drifter_controller *c, drifter_real w0, drifter_real depth)
{
    int device;
    drifter_real model_rate;
    if (!DRIFTER_RATE_MPC_ADAPT || w0 == DR(0.0))
        return w0;
    device = w0 > DR(0.0) ? VALVE : PUMP;
    if (c->est.verified[device])
        return w0;
    model_rate = w0 > DR(0.0) ? rm_valve_rate(depth, DR(DRIFTER_RATE_MPC_K_PQ)) : DR(DRIFTER_RATE_MPC_K_P);
    if (DR_FABS(w0) >= (DR(1.0) - DR(1e-6)) * (rm_planning_scale(&c->est, device) * model_rate))
        return DR_COPYSIGN(model_rate, w0);
    return w0;
}

/* The failure policy (Controller.solver_failed): count, drop the warm start, hold. */
static drifter_real rm_failed(drifter_controller *c, const drifter_real x[3])
{
    c->failures += 1;
    rm_drop_warm_start(c);
    return x[2];
}

static drifter_real rm_step(drifter_controller *c, drifter_real t, const drifter_real x[3], drifter_real r)
{
    drifter_real u_c;
    if (DRIFTER_RATE_MPC_ADAPT && c->have_last
        && DR_FABS(t - c->last_t - DR(DRIFTER_RATE_MPC_DT)) < DR(1e-9)) {
        rm_estimator_update(&c->est, c->last_x, c->last_u, x, DR(DRIFTER_RATE_MPC_DT));
        rm_model(c);
    }
    if (!c->have_r || r != c->r) {
        /* A new setpoint: its direction and size set the overshoot bound. */
        drifter_real gap = r - x[0];
        if (gap != DR(0.0))
            c->dir = gap > DR(0.0) ? DR(1.0) : DR(-1.0);
        c->step_size = DR_FABS(gap) > DR(1e-3) ? DR_FABS(gap) : DR(1e-3);
        c->r = r;
        c->have_r = 1;
        c->have_start = 0; /* the old working set belongs to another problem */
    }
    if (rm_plan(c, x, r)) {
        u_c = rm_failed(c, x);
    } else {
        drifter_real move = rm_probe(c, c->w[0], x[0]) * DR(DRIFTER_RATE_MPC_DT);
        u_c = DR_FABS(move) < DR(DRIFTER_RATE_MPC_MIN_MOVE) ? x[2] : x[2] + move;
    }
    c->have_last = 1;
    c->last_t = t;
    c->last_x[0] = x[0];
    c->last_x[1] = x[1];
    c->last_x[2] = x[2];
    c->last_u = u_c;
    return u_c;
}

/* -- the interface ------------------------------------------------------------------------ */

void drifter_controller_init(drifter_controller *c)
{
    int j;
    drifter_real t = DR(0.0);
    drifter_qpb_init(&c->work.qp);
    for (j = 0; j < N; ++j) {
        c->h[j] = j < DRIFTER_RATE_MPC_HORIZON ? DR(DRIFTER_RATE_MPC_DT) : DR(DRIFTER_RATE_MPC_COARSE_DT);
        t += c->h[j];
        c->tn[j] = t;
        /* (work.pre shares the QP's workspace, which drifter_qpb_init has cleared.) */
        c->d_pred[j] = c->v_pred[j] = c->d_c[j] = c->v_c[j] = DR(0.0);
        c->E[j] = c->psi0[j] = c->sv[j] = DR(0.0);
        /* Overshoot row j: its j + 2 entries; end-stop row j: the first j + 2 of the shared one. */
        c->row_start[j] = ROW(j);
        c->row_len[j] = j + 2;
        c->row_start[N + j] = END_ROW;
        c->row_len[N + j] = j + 2;
    }
    for (j = 0; j < DRIFTER_RATE_MPC_ROWS; ++j)
        c->rows[j] = DR(0.0);
    for (j = 0; j < N; ++j)
        c->rows[END_ROW + 1 + j] = c->h[j];
    for (j = 0; j < NZ * (NZ + 1) / 2; ++j)
        c->H[j] = DR(0.0);
    for (j = 0; j < NC; ++j) {
        c->lower[j] = c->upper[j] = DR(0.0);
        c->start[j] = 0;
    }
    for (j = 0; j < NZ; ++j)
        c->f[j] = c->z[j] = DR(0.0);
    c->start_rows = 0;
    rm_drop_warm_start(c);
    c->have_r = 0;
    c->r = DR(0.0);
    c->dir = DR(1.0);
    c->step_size = DR(1.0);
    rm_estimator_reset(&c->est);
    rm_model(c);
    c->have_last = 0;
    c->last_t = DR(0.0);
    c->last_x[0] = c->last_x[1] = c->last_x[2] = DR(0.0);
    c->last_u = DR(0.0);
    c->failures = 0;
    c->slack = DR_NAN;
    c->qp_status = DRIFTER_QP_OK;
}

drifter_real drifter_controller_step(drifter_controller *c, drifter_real t, const drifter_real x[3],
                                     drifter_real r)
{
    drifter_real xs[3], u_c;
    if (!DR_ISFINITE(x[0]) || !DR_ISFINITE(x[1]) || !DR_ISFINITE(x[2]) || !DR_ISFINITE(t)
        || !(r >= DR(0.0) && r <= DR(DRIFTER_RATE_MPC_MAX_DEPTH)))
        return DR_NAN;
    /* Readings beyond the surface or the end stops are taken as at them (sensor noise). */
    xs[0] = x[0] > DR(0.0) ? x[0] : DR(0.0);
    xs[1] = x[1];
    xs[2] = rm_clip(x[2], DR(DRIFTER_RATE_MPC_U_MIN), DR(DRIFTER_RATE_MPC_U_MAX));
    u_c = rm_step(c, t, xs, r);
    if (!DR_ISFINITE(u_c))
        u_c = rm_failed(c, xs);
    return rm_clip(u_c, DR(DRIFTER_RATE_MPC_U_MIN), DR(DRIFTER_RATE_MPC_U_MAX));
}

int drifter_controller_changed(const drifter_controller *c)
{
    (void)c;
    return 1; /* rate-mpc has no "leave the actuator as it is" answer */
}

void drifter_controller_restart(drifter_controller *c)
{
    rm_drop_warm_start(c);
}

void drifter_controller_reframe(drifter_controller *c, drifter_real shift)
{
    if (c->have_last && shift != DR(0.0)) {
        c->last_x[2] -= shift;
        c->last_u -= shift;
    }
}

int drifter_controller_failures(const drifter_controller *c)
{
    return c->failures;
}
