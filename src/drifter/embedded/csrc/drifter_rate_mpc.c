/* drifter_rate_mpc: rate-mpc, ported from drifter.controllers.rate_mpc, rate_model,
 * rate_learning and base.Controller, formula by formula (the same branches and, where
 * rounding could tip a decision, the same order of operations). See the header. */
#include "drifter_rate_mpc.h"

#define N DRIFTER_RATE_MPC_N
#define NZ DRIFTER_RATE_MPC_NZ
/* d_G[j][k], while the overshoot rows of A still hold it unscaled. */
#define DG(c, j, k) ((c)->A[(j) * NZ + (k)])
#define PUMP 0
#define VALVE 1

/* -- physics (drifter.physics) ------------------------------------------------------- */

/* valve_rate(depth, k_pq, k_dp, dp0) = k_pq sqrt(max(0, k_dp d + dp0)). */
static drifter_real rm_valve_rate(drifter_real depth, drifter_real k_pq)
{
    drifter_real q = DR(DRIFTER_RATE_MPC_K_DP) * depth + DR(DRIFTER_RATE_MPC_DP0);
    return k_pq * DR_SQRT(q > DR(0.0) ? q : DR(0.0));
}

/* exp(x) - 1 without the cancellation near 0 (Kahan: the rounding of exp(x) cancels in
   (u - 1) / log(u)); math.h's expm1 is not among the common macros. */
static drifter_real rm_expm1(drifter_real x)
{
    drifter_real u = DR_EXP(x);
    if (u == DR(1.0))
        return x;
    if (u - DR(1.0) == DR(-1.0))
        return DR(-1.0);
    return (u - DR(1.0)) * x / DR_LOG(u);
}

static drifter_real rm_clip(drifter_real v, drifter_real lo, drifter_real hi)
{
    drifter_real m = v > lo ? v : lo;
    return m < hi ? m : hi;
}

/* -- the prediction model (rate_model) ------------------------------------------------- */

/* exp(-a x) and its iterated integrals psi0, chi0, chi1 at x (rate_model._kernels). */
static void rm_kernels(drifter_real a, drifter_real x, drifter_real *E, drifter_real *psi0,
                       drifter_real *chi0, drifter_real *chi1)
{
    drifter_real ax = a * x;
    drifter_real ax3 = DR_POW(ax, DR(3.0));
    *E = DR_EXP(-ax);
    if (ax < DR(1e-3)) {
        *psi0 = x * (DR(1.0) - ax / DR(2.0) + ax * ax / DR(6.0) - ax3 / DR(24.0));
        *chi0 = x * x * (DR(0.5) - ax / DR(6.0) + ax * ax / DR(24.0) - ax3 / DR(120.0));
        *chi1 = DR_POW(x, DR(3.0))
                * (DR(1.0) / DR(6.0) - ax / DR(24.0) + ax * ax / DR(120.0) - ax3 / DR(720.0));
    } else {
        *psi0 = -rm_expm1(-ax) / a;
        *chi0 = (x - *psi0) / a;
        *chi1 = (DR(0.5) * x * x - *chi0) / a;
    }
}

/* np.interp(v, tn, fp) for the node times tn (increasing), as NumPy computes it. */
static drifter_real rm_interp(const drifter_real *tn, const drifter_real *fp, drifter_real v)
{
    int j;
    if (v > tn[N - 1])
        return fp[N - 1];
    if (v < tn[0])
        return fp[0];
    for (j = 0; j < N - 1 && !(tn[j + 1] > v); ++j) {
    }
    if (j == N - 1 || tn[j] == v)
        return fp[j];
    return (fp[j + 1] - fp[j]) / (tn[j + 1] - tn[j]) * (v - tn[j]) + fp[j];
}

/* predict(x, v_lin, w_lin, up_rate, model, h): d = d_c + d_G w, v = v_c + v_G w (d_G in the
   first N columns of A's first N rows). */
static void rm_predict(drifter_controller *c, const drifter_real x[3], const drifter_real *v_lin,
                       const drifter_real *w_lin, const drifter_real *up_rate)
{
    drifter_real *alpha = c->alpha, *cdrag = c->cdrag, *psi0 = c->psi0, *chi0 = c->chi0, *sv = c->sv;
    drifter_real *sd = c->sd, *Fv = c->Fv, *Fd = c->Fd, *a = c->a, *C = c->C;
    drifter_real beta = c->beta, d0 = x[0], v0 = x[1], u0 = x[2], sum;
    int j, k, l;
    for (j = 0; j < N; ++j) {
        drifter_real h = c->h[j], E, unused, rate, tau, rest, g, psi_rest, chi_rest, chi0_tau, chi1_tau;
        drifter_real inv_tau, ramp_v, ramp_d;
        alpha[j] = DR(2.0) * c->kappa * DR_FABS(v_lin[j]);
        cdrag[j] = c->kappa * v_lin[j] * DR_FABS(v_lin[j]);
        rm_kernels(alpha[j], h, &E, &psi0[j], &chi0[j], &unused);
        /* actuator_forcing: the device at full rate for tau, then holding. */
        rate = w_lin[j] > DR(0.0) ? up_rate[j] : c->pump_rate;
        tau = rm_clip(DR_FABS(w_lin[j]) * h / (rate > DR(1e-12) ? rate : DR(1e-12)), DR(0.0), h);
        rest = h - tau;
        rm_kernels(alpha[j], rest, &g, &psi_rest, &chi_rest, &unused);
        rm_kernels(alpha[j], tau, &E, &unused, &chi0_tau, &chi1_tau);
        inv_tau = tau > DR(0.0) ? DR(1.0) / tau : DR(0.0);
        ramp_v = g * chi0_tau * inv_tau;
        ramp_d = (psi_rest * DR(0.5) * tau * tau + g * chi1_tau) * inv_tau;
        sv[j] = h * psi_rest;
        sd[j] = h * chi_rest;
        Fv[j] = w_lin[j] * (h * ramp_v + sv[j]);
        Fd[j] = w_lin[j] * (h * ramp_d + sd[j]);
        a[j] = psi0[j] * (beta * u0 + cdrag[j]) + beta * (Fv[j] - sv[j] * w_lin[j]);
    }
    C[0] = DR(0.0);
    for (j = 0; j < N; ++j)
        C[j + 1] = C[j] + alpha[j] * c->h[j];
    /* v_c = exp(-C) v0 + P a and v_G = P M, P[j][l] = exp(-(C_{j+1} - C_{l+1})) for l <= j,
       M[l][k] = beta psi0_l h_k (k < l), beta sv_l (k = l): one exponential per (j, l). */
    for (j = 0; j < N; ++j) {
        drifter_real *vg = c->v_G + j * N, pa = DR(0.0);
        for (k = 0; k < N; ++k)
            vg[k] = DR(0.0);
        for (l = 0; l <= j; ++l) {
            drifter_real e = C[j + 1] - C[l + 1];
            drifter_real p = DR_EXP(-(e > DR(0.0) ? e : DR(0.0)));
            drifter_real bp = beta * psi0[l];
            pa += p * a[l];
            for (k = 0; k < l; ++k)
                vg[k] += p * (bp * c->h[k]);
            vg[l] += p * (beta * sv[l]);
        }
        c->v_c[j] = DR_EXP(-C[j + 1]) * v0 + pa;
    }
    /* Depth increments over sample j use the velocity at its start (v0, then v_1 ..). */
    sum = DR(0.0);
    for (j = 0; j < N; ++j) {
        drifter_real vs_c = j == 0 ? v0 : c->v_c[j - 1];
        drifter_real inc = psi0[j] * vs_c + chi0[j] * (beta * u0 + cdrag[j])
                           + beta * (Fd[j] - sd[j] * w_lin[j]);
        drifter_real bc = beta * chi0[j];
        drifter_real *dg = c->A + j * NZ;
        const drifter_real *prev = c->A + (j - 1) * NZ, *vs = c->v_G + (j - 1) * N;
        sum += inc;
        c->d_c[j] = d0 + sum;
        for (k = 0; k < N; ++k) {
            drifter_real g = j > 0 ? psi0[j] * vs[k] : DR(0.0);
            if (k < j)
                g += bc * c->h[k];
            if (k == j)
                g += beta * sd[j];
            dg[k] = j > 0 ? prev[k] + g : g;
        }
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
    if (DR_FABS(asked) - DR_FABS(du) > DR(0.02) * model_rate * h && du * asked > DR(0.0)) {
        drifter_real s = DR_FABS(du) / full;
        s = s > DR(0.5) ? s : DR(0.5);
        e->scale[device] = s < DR(1.0) ? s : DR(1.0);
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
}

/* One linearisation and solve; 0 when solved (c->w, d_pred, v_pred then the new plan). */
static int rm_iterate(drifter_controller *c, const drifter_real x[3], drifter_real r, drifter_real shift)
{
    drifter_real *v_b = c->v_b, *d_b = c->d_b, *v_lin = c->v_lin, *w_lin = c->w_lin, *w_new = c->w_new;
    drifter_real qv, qu, allow, reach, u0 = x[2], k_pq = c->valve_scale * DR(DRIFTER_RATE_MPC_K_PQ);
    int i, j, k, m, ends;
    v_b[0] = x[1];
    d_b[0] = x[0];
    for (j = 0; j < N; ++j) {
        drifter_real later = c->tn[j] + shift;
        v_b[j + 1] = rm_interp(c->tn, c->v_pred, later);
        d_b[j + 1] = rm_interp(c->tn, c->d_pred, later);
    }
    for (j = 0; j < N; ++j) {
        drifter_real later = c->tn[j] + shift, start = later - c->h[j], shallow;
        v_lin[j] = DR(0.5) * (v_b[j] + v_b[j + 1]);
        shallow = d_b[j] < d_b[j + 1] ? d_b[j] : d_b[j + 1];
        c->hi[j] = rm_valve_rate(shallow > DR(0.0) ? shallow : DR(0.0), k_pq);
        c->lo[j] = -c->pump_rate;
        /* The plan in force at the start of interval j: searchsorted(tn, start, "right"). */
        for (k = 0; k < N && c->tn[k] <= start; ++k) {
        }
        w_lin[j] = rm_clip(c->w[k < N - 1 ? k : N - 1], c->lo[j], c->hi[j]);
    }
    rm_predict(c, x, v_lin, w_lin, c->hi);
    /* Cost: sum_j q (h_j / dt) (d_j - r)^2 + terminal + rho |w|^2 + rho_s (s + s^2). */
    qv = DR(DRIFTER_RATE_MPC_Q_TERMINAL) / (DR(DRIFTER_RATE_MPC_V_SCALE) * DR(DRIFTER_RATE_MPC_V_SCALE));
    qu = DR(DRIFTER_RATE_MPC_Q_TERMINAL) / (DR(DRIFTER_RATE_MPC_U_SCALE) * DR(DRIFTER_RATE_MPC_U_SCALE));
    for (i = 0; i < N; ++i) {
        const drifter_real *gv = c->v_G + (N - 1) * N;
        drifter_real fi = DR(0.0);
        for (k = 0; k <= i; ++k) {
            drifter_real s = DR(0.0), hik;
            for (j = 0; j < N; ++j)
                s += DG(c, j, i) * (DG(c, j, k) * (DR(DRIFTER_RATE_MPC_Q) * c->weight[j]));
            hik = DR(2.0) * (s + qv * (gv[i] * gv[k]) + qu * (c->h[i] * c->h[k]));
            if (i == k)
                hik += DR(2.0) * DR(DRIFTER_RATE_MPC_RHO);
            c->H[i * NZ + k] = c->H[k * NZ + i] = hik;
        }
        for (j = 0; j < N; ++j)
            fi += DG(c, j, i) * (DR(DRIFTER_RATE_MPC_Q) * c->weight[j]) * (c->d_c[j] - r);
        c->f[i] = DR(2.0) * (fi + qv * c->v_c[N - 1] * gv[i] + qu * u0 * c->h[i]);
        c->H[i * NZ + N] = c->H[N * NZ + i] = DR(0.0);
    }
    c->H[N * NZ + N] = DR(2.0) * DR(DRIFTER_RATE_MPC_RHO_SLACK);
    c->f[N] = DR(DRIFTER_RATE_MPC_RHO_SLACK);
    /* Rows: the one-sided overshoot bound, then the end stops when reachable. */
    allow = DR(DRIFTER_RATE_MPC_OVERSHOOT_ALLOW) * c->step_size;
    if (c->dir * (x[0] - r) > allow)
        allow = c->dir * (x[0] - r);
    for (j = 0; j < N; ++j) {
        for (k = 0; k < N; ++k)
            c->A[j * NZ + k] *= c->dir;
        c->A[j * NZ + N] = DR(-1.0);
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
            for (k = 0; k < N; ++k)
                c->A[(N + j) * NZ + k] = k <= j ? c->h[k] : DR(0.0);
            c->A[(N + j) * NZ + N] = DR(0.0);
            c->lower[NZ + N + j] = DR(DRIFTER_RATE_MPC_U_MIN) - u0;
            c->upper[NZ + N + j] = DR(DRIFTER_RATE_MPC_U_MAX) - u0;
        }
        m = 2 * N;
    }
    for (j = 0; j < N; ++j) {
        c->lower[j] = c->lo[j];
        c->upper[j] = c->hi[j];
    }
    c->lower[N] = DR(0.0);
    c->upper[N] = DR_INF;
    c->qp_status = drifter_qp_solve(&c->qp, NZ, m, c->H, c->f, c->A, c->lower, c->upper, c->z);
    if (c->qp_status != DRIFTER_QP_OK) {
        c->slack = DR_NAN;
        return 1;
    }
    c->slack = c->z[N];
    for (j = 0; j < N; ++j)
        w_new[j] = rm_clip(c->z[j], c->lo[j], c->hi[j]);
    /* The new plan and its prediction: the next step's linearisation. */
    for (j = 0; j < N; ++j) {
        drifter_real dd = DR(0.0), dv = DR(0.0);
        for (k = 0; k < N; ++k) {
            dd += c->dir * c->A[j * NZ + k] * w_new[k];
            dv += c->v_G[j * N + k] * w_new[k];
        }
        c->d_pred[j] = c->d_c[j] + dd;
        c->v_pred[j] = c->v_c[j] + dv;
    }
    for (j = 0; j < N; ++j)
        c->w[j] = w_new[j];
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
    drifter_qp_init(&c->qp);
    for (j = 0; j < N; ++j) {
        c->h[j] = j < DRIFTER_RATE_MPC_HORIZON ? DR(DRIFTER_RATE_MPC_DT) : DR(DRIFTER_RATE_MPC_COARSE_DT);
        t += c->h[j];
        c->tn[j] = t;
        c->weight[j] = c->h[j] / DR(DRIFTER_RATE_MPC_DT);
        c->d_pred[j] = c->v_pred[j] = c->d_c[j] = c->v_c[j] = c->lo[j] = c->hi[j] = DR(0.0);
    }
    for (j = 0; j < N * N; ++j)
        c->v_G[j] = DR(0.0);
    for (j = 0; j < NZ * NZ; ++j)
        c->H[j] = DR(0.0);
    for (j = 0; j < 2 * N * NZ; ++j)
        c->A[j] = DR(0.0);
    for (j = 0; j < NZ + 2 * N; ++j)
        c->lower[j] = c->upper[j] = DR(0.0);
    for (j = 0; j < NZ; ++j)
        c->f[j] = c->z[j] = DR(0.0);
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

int drifter_controller_failures(const drifter_controller *c)
{
    return c->failures;
}
