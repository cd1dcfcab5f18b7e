/* drifter_ekf: the extended Kalman filter of drifter.estimators.ekf.EKF (still water, "ou" or "waves"), see drifter_ekf.h.
 *
 * The model step's physics (the actuator's law, the forces, one RK4 sub-step, the water's own
 * motion) is generated from the Python's definitions into drifter_ekf_model.c
 * (drifter.embedded._ekf), one model per water of the pilot's filters. The rest of the numerics
 * follow the Python line by line (drifter.estimators.base.GaussianEstimator,
 * drifter.estimators.ekf.EKF, drifter.physics): the same formulas in the same order, so that
 * in double precision the two differ by rounding alone. Python's max(a, b) and min(a, b)
 * are written out as comparisons (drifter_py_max, drifter_py_min of drifter_physics.h): they
 * keep the first argument on a tie or a NaN, unlike fmax and fmin. Where the C departs from
 * the Python it is said below.
 */
#include "drifter_ekf.h"
#include "drifter_ekf_model.h"
#include "drifter_physics.h"

#define N_ DRIFTER_EKF_NMAX
#define D_ 0 /* state indices */
#define V_ 1
#define U_ 2
#define B_ 3
#define W_ 4 /* the water's velocity ("ou", "waves") */
#define Q_ 5 /* the waves' quadrature ("waves") */

/* drifter.physics.air_force [N] at `depth` [m] of the air trapped at the surface (its k_dp V0). */
static drifter_real air_force(drifter_real depth)
{
    return DR(DRIFTER_EKF_AIR_COEF) *
           (DR(1.0) - DR(DRIFTER_EKF_P_ATM) / (DR(DRIFTER_EKF_P_ATM) + DR(DRIFTER_EKF_K_DP) * depth));
}

/* drifter.physics.hull_force [N] at `depth` [m] (its coefficient 1e3 k_dp^2 V_h gamma). */
static drifter_real hull_force(drifter_real depth) { return DR(DRIFTER_EKF_HULL_COEF) * depth; }

/* The actuator's move over dt from x under u_c: [move, run, rate] (the kind's generated move). */
static void actuator(const drifter_ekf_kind *kind, const drifter_real x[N_], drifter_real u_c, drifter_real dt,
                     int new_target, drifter_real moved[3])
{
    drifter_real inputs[3];
    /* A new target starts a device (it runs its minimum on-time); an old one not yet reached
     * is the same run going on. */
    inputs[0] = u_c;
    inputs[1] = new_target ? DR(1.0) : DR(0.0);
    inputs[2] = dt;
    drifter_ekf_move(kind->model, x, inputs, moved); /* the move [unit], the device's run [s], its rate */
}

/* EKF._step: the model over dt from the state x with the actuator's move `moved` (actuator()); end =
 * the state after it (b does not move). inc = the same as increments from x (what
 * DRIFTER_EKF_INCREMENTS differences): the sums of the RK4 steps' increments, the surface's floor
 * setting them back to -x. Each RK4 sub-step and the water's own motion are the generated
 * functions of drifter_ekf_model.c (the kind's model); this composes them as EKF._step does. */
static void step(const drifter_ekf_kind *kind, const drifter_real x[N_], const drifter_real moved[3],
                 drifter_real dt, drifter_real end[N_], drifter_real inc[N_])
{
    drifter_real inputs[6], sub[2], turned[N_];
    drifter_real d = x[D_], v = x[V_], h, t = DR(0.0), dd = DR(0.0), dv = DR(0.0);
    /* Python's 1e-9 keeps dt = 0.5 n from taking n + 1 sub-steps; float's rounding of dt needs
     * a wider margin (a few dozen of its epsilons), double keeps Python's. */
    const drifter_real slack = DR(64.0) * DR_EPS > DR(1e-9) ? DR(64.0) * DR_EPS : DR(1e-9);
    int n, i;
    n = (int)DR_CEIL(dt / DR(DRIFTER_EKF_MAX_SUBSTEP) - slack);
    if (n < 1)
        n = 1;
    h = dt / (drifter_real)n;
    for (i = 0; i < n; i++) {
        inputs[0] = t;
        inputs[1] = d;
        inputs[2] = v;
        inputs[3] = h;
        inputs[4] = moved[2];
        inputs[5] = moved[1];
        drifter_ekf_rk4(kind->model, x, inputs, sub);
        d += sub[0];
        v += sub[1];
        dd += sub[0];
        dv += sub[1];
        if (d < DR(0.0)) { /* the surface: a rising drifter stops there */
            d = DR(0.0);
            v = DR(0.0);
            dd = -x[D_];
            dv = -x[V_];
        }
        t += h;
    }
    drifter_ekf_turn(kind->model, x, &dt, turned);
    for (i = B_; i < kind->n; i++) {
        end[i] = turned[i];
        inc[i] = turned[i] - x[i];
    }
    end[D_] = d;
    end[V_] = v;
    end[U_] = x[U_] + moved[0];
    inc[D_] = dd;
    inc[V_] = dv;
    inc[U_] = moved[0];
}

/* GaussianEstimator._start: the prior, with the readings (NaN: missing) for depth and actuator. */
static void start(drifter_ekf *e, drifter_real depth, drifter_real actuator)
{
    const drifter_ekf_kind *kind = e->kind;
    int i, j;
    drifter_real var[N_];
    for (i = 0; i < kind->n; i++) {
        e->x[i] = kind->mean[i];
        var[i] = kind->var[i];
    }
    if (!DR_ISNAN(depth)) {
        e->x[D_] = depth;
        var[D_] = DR(DRIFTER_EKF_R_DEPTH);
    }
    if (!DR_ISNAN(actuator)) {
        e->x[U_] = actuator;
        var[U_] = DR(DRIFTER_EKF_R_ACTUATOR);
    }
    for (i = 0; i < kind->n; i++)
        for (j = 0; j < kind->n; j++)
            e->P[i][j] = i == j ? var[i] : DR(0.0);
    e->log_likelihood = DR(0.0);
}

/* ekf._bound: the extra state i kept physical (the frequency within 4x its prior, the heave's push
 * per metre <= 0: stable stratification). */
static drifter_real bound(const drifter_ekf_kind *kind, int i, drifter_real value)
{
    if (i == kind->heave)
        return drifter_py_min(value, DR(0.0));
    if (i == kind->omega)
        return drifter_py_min(drifter_py_max(value, kind->omega_low), kind->omega_high);
    return value;
}

/* EKF._finished: whether the actuator's move to a target `ahead` [unit] of it ends on it within
 * the sample however its device's rate errs by MOVE_ERROR (a device stops on its target), a new
 * target's minimum run aside (it may overshoot). */
static int finished(drifter_real ahead, int new_target, drifter_real depth, drifter_real dt)
{
    const drifter_real size = DR_FABS(ahead);
    drifter_real rate, least;
    /* Within the slowest rate's margin (the pump's or the valve's at the surface) it is, whatever
     * the depth: no square root for a hair of a move. */
    if (!new_target && size <= DR(DRIFTER_EKF_FINISHED_LEAST) * dt)
        return 1;
    if (ahead > DR(0.0)) {
        rate = drifter_valve_rate(drifter_py_max(depth, DR(0.0)), DR(DRIFTER_EKF_K_PQ), DR(DRIFTER_EKF_K_DP),
                                  DR(DRIFTER_EKF_DP0));
        least = DR(DRIFTER_EKF_VALVE_MIN_ON);
    } else {
        rate = DR(DRIFTER_EKF_K_P);
        least = DR(DRIFTER_EKF_PUMP_MIN_ON);
    }
    return size <= (DR(1.0) - DR(DRIFTER_EKF_MOVE_ERROR)) * rate * dt && !(new_target && size < least * rate);
}

/* EKF._predict: mean and covariance over dt under u_c. Returns 0 when they are not finite (Python's
 * FloatingPointError), the filter then left as it was but for `held`. */
static int predict(drifter_ekf *e, drifter_real dt, drifter_real u_c)
{
    const drifter_ekf_kind *kind = e->kind;
    const int n = kind->n;
    drifter_real nxt[N_], ninc[N_], F[N_][N_], FP[N_][N_], P[N_][N_], Q[N_][N_], nominal[3];
    drifter_real net, accel_noise, qa, mean0, move;
    int new_target = u_c != e->held; /* NaN held (no interval yet): new */
    int floored, down, i, j, k, ok = 1;
    const drifter_real *x = e->x;
    const int done = DRIFTER_EKF_FINISHED_MOVES && finished(u_c - x[U_], new_target, x[D_], dt);
    actuator(kind, x, u_c, dt, new_target, nominal);
    step(kind, x, nominal, dt, nxt, ninc);
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            F[i][j] = i == j ? DR(1.0) : DR(0.0);
    floored = nxt[D_] == DR(0.0);
    /* A move up that ends on its target: the actuator bumped down, away from it (EKF._transition). */
    down = done && u_c > x[U_];
    for (j = 0; j < n; j++) {
        drifter_real bumped[N_], moved[N_], minc[N_], move[3];
        drifter_real h = j == U_ && down ? -kind->steps[j] : kind->steps[j], bump = h;
        int side;
        for (side = 0; side < 2; side++) {
            bump = side == 0 ? h : -h;
            for (k = 0; k < n; k++)
                bumped[k] = x[k];
            bumped[j] += bump;
            /* A state the actuator's move does not depend on leaves it as it was. */
            if (kind->moving[j])
                actuator(kind, bumped, u_c, dt, new_target, move);
            step(kind, bumped, kind->moving[j] ? move : nominal, dt, moved, minc);
            /* A difference across the surface's floor is no derivative: bump the other way. */
            if ((moved[D_] == DR(0.0)) == floored)
                break;
        }
        /* The rows of the states the model moves: depth, velocity, actuator, the water's velocity
         * and quadrature (the offset's, the heave's and the frequency's stay the identity's). */
        for (i = 0; i < n; i++) {
            if (!kind->moved[i])
                continue;
#if DRIFTER_EKF_INCREMENTS
            drifter_real realised = bumped[j] - x[j];
            F[i][j] = ((i == j ? realised : DR(0.0)) + (minc[i] - ninc[i])) / realised;
#else
            F[i][j] = (moved[i] - nxt[i]) / bump;
#endif
        }
    }
    for (i = W_; i < n; i++)
        nxt[i] = bound(kind, i, nxt[i]);
    e->held = u_c;
    /* process_noise(dt, accel noise, actuator_drift, offset_drift), then the EKF's terms. */
    net = x[U_] - x[B_];
    accel_noise = DR(DRIFTER_EKF_ACCEL_NOISE) +
                  DR(DRIFTER_EKF_MODEL_ERROR) * (DR(DRIFTER_EKF_K) * x[V_] * x[V_] + DR(DRIFTER_EKF_K_UF) * DR_FABS(net)) /
                      DR(DRIFTER_EKF_M);
    qa = accel_noise * accel_noise;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            Q[i][j] = DR(0.0);
    Q[0][0] = qa * (dt * dt * dt) / DR(3.0);
    Q[0][1] = qa * (dt * dt) / DR(2.0);
    Q[1][0] = Q[0][1];
    Q[1][1] = qa * dt;
    Q[2][2] = DR(DRIFTER_EKF_ACTUATOR_DRIFT2) * dt;
    if (!done) {  /* a move that ends on its target adds no error */
        move = DR(DRIFTER_EKF_MOVE_ERROR) * (nxt[U_] - x[U_]);
        Q[2][2] += move * move;
    }
    /* Random water carries a holding drifter at about its std: that is no travel. */
    Q[3][3] = DR(DRIFTER_EKF_OFFSET_DRIFT2) * dt +
              DR(DRIFTER_EKF_OFFSET_PER_METRE2)
                  * drifter_py_max(DR_FABS(x[V_]) - (DR(DRIFTER_EKF_HOLD_SPEED) + kind->water_std), DR(0.0)) * dt;
    /* EKF._drift: "ou"'s water velocity an Ornstein-Uhlenbeck process of its stationary variance,
     * the other extra states random walks. */
    for (i = W_; i < n; i++)
        Q[i][i] = kind->water == DRIFTER_EKF_OU && i == W_
                      ? kind->water_var * (dt == DR(DRIFTER_EKF_DT) ? DR(DRIFTER_EKF_WATER_RENEWAL_DT)
                                           : -DR_EXPM1(DR(-2.0) * dt / DR(DRIFTER_EKF_WATER_CORRELATION)))
                      : kind->drift[i] * dt;
#if DRIFTER_EKF_NMAX > W_ /* a filter with the water */
    if (kind->water == DRIFTER_EKF_OU) {
        /* EKF._carried: the water's random acceleration carries the drifter, its velocity the
         * water's increment and its depth half of it times dt (fully correlated noise). */
        const drifter_real q = Q[W_][W_], g0 = DR(0.5) * dt;
        Q[0][0] += q * (g0 * g0);
        Q[0][1] += q * g0;
        Q[1][0] += q * g0;
        Q[0][W_] += q * g0;
        Q[W_][0] += q * g0;
        Q[1][1] += q;
        Q[1][W_] += q;
        Q[W_][1] += q;
    }
#endif
    mean0 = nxt[D_];
    if (mean0 <= DR(0.0)) {
        /* At the surface the model's floor hides whether the drifter is about to leave: keep the
         * velocity uncertain, so that leaving is taken for motion, not for a wrong offset. */
        Q[1][1] += DR(DRIFTER_EKF_VELOCITY_VAR) * dt;
    }
    /* P = F P F^T + Q, its upper triangle mirrored: symmetric by construction. A row of F the
     * model does not move is the identity's, whose products are the other factor's row exactly
     * (the covariance is finite): they are copied, not summed. */
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            drifter_real sum = DR(0.0);
            if (!kind->moved[i]) {
                FP[i][j] = e->P[i][j];
                continue;
            }
            for (k = 0; k < n; k++)
                sum += F[i][k] * e->P[k][j];
            FP[i][j] = sum;
        }
    for (i = 0; i < n; i++)
        for (j = i; j < n; j++) {
            drifter_real sum = DR(0.0);
            if (kind->moved[j]) {
                for (k = 0; k < n; k++)
                    sum += FP[i][k] * F[j][k];
            } else {
                sum = FP[i][j];
            }
            P[i][j] = sum + Q[i][j];
            P[j][i] = P[i][j];
            ok = ok && DR_ISFINITE(P[i][j]);
        }
    for (i = 0; i < n; i++)
        ok = ok && DR_ISFINITE(nxt[i]);
    if (!ok)
        return 0;
    for (i = 0; i < n; i++)
        e->x[i] = nxt[i];
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            e->P[i][j] = P[i][j];
    return 1;
}

/* GaussianEstimator._fuse: the scalar update of state `index` by a reading of sensor `channel`
 * (0 depth, 1 actuator), with gating. The covariance in double precision as Python updates it,
 * P - K P[index]; in single precision in Joseph form, (I - K e^T) P (I - K e^T)^T + r K K^T,
 * upper triangle mirrored: the same in exact arithmetic, but it keeps P symmetric and positive
 * in float. */
static void fuse(drifter_ekf *e, int channel, int index, drifter_real value)
{
    const int n = e->kind->n;
    const drifter_real r = channel == 0 ? DR(DRIFTER_EKF_R_DEPTH) : DR(DRIFTER_EKF_R_ACTUATOR);
    drifter_real s = e->P[index][index] + r;
    drifter_real innovation = value - e->x[index];
    drifter_real gain[N_], M[N_][N_];
    int trusted_again, a, b;
    if (channel == 0) {
        /* The reading's predictive log density, a gated one at the gate's bound. */
        drifter_real squared = drifter_py_min(innovation * innovation / s, DR(DRIFTER_EKF_GATE2));
        e->log_likelihood -= DR(0.5) * (squared + DR_LOG(DR(DRIFTER_EKF_TWO_PI) * s));
    }
    trusted_again = e->streak[channel] >= DRIFTER_EKF_MAX_REJECTIONS;
    if (innovation * innovation > DR(DRIFTER_EKF_GATE2) * s && !trusted_again) {
        e->streak[channel] += 1;
        e->rejected += 1;
        return;
    }
    if (trusted_again) {
        e->P[index][index] += innovation * innovation; /* trust again: widen, then fuse */
        s = e->P[index][index] + r;
    }
    e->streak[channel] = 0;
    for (a = 0; a < n; a++)
        gain[a] = e->P[a][index] / s;
    for (a = 0; a < n; a++)
        e->x[a] = e->x[a] + gain[a] * innovation;
    for (a = 0; a < n; a++)
        for (b = 0; b < n; b++)
            M[a][b] = e->P[a][b] - gain[a] * e->P[index][b];
#ifdef DRIFTER_SINGLE
    for (a = 0; a < n; a++)
        for (b = a; b < n; b++) {
            e->P[a][b] = M[a][b] - M[a][index] * gain[b] + r * gain[a] * gain[b];
            e->P[b][a] = e->P[a][b];
        }
#else
    for (a = 0; a < n; a++)
        for (b = 0; b < n; b++)
            e->P[a][b] = M[a][b];
#endif
}

/* EKF._neutral: the estimated neutral point [unit] at `depth` [m]. */
static drifter_real neutral(const drifter_ekf *e, drifter_real depth)
{
    drifter_real force = air_force(depth) + hull_force(depth);
    return e->x[B_] - force / DR(DRIFTER_EKF_K_UF);
}

#if DRIFTER_EKF_NMAX > Q_ /* a filter with the waves */
/* The waves' frequency [rad/s]: the state, or the prior's where it is none. */
static drifter_real omega(const drifter_ekf *e)
{
    return e->kind->omega >= 0 ? e->x[e->kind->omega] : e->kind->omega0;
}
#endif

void drifter_ekf_init(drifter_ekf *e, int kind)
{
    int i, j;
    e->kind = &drifter_ekf_kinds[kind];
    for (i = 0; i < N_; i++) {
        e->x[i] = DR(0.0);
        for (j = 0; j < N_; j++)
            e->P[i][j] = DR(0.0);
    }
    e->t = DR(0.0);
    e->held = DR_NAN;
    e->log_likelihood = DR(0.0);
    e->started = 0;
    e->streak[0] = 0;
    e->streak[1] = 0;
    e->rejected = 0;
    e->restarts = 0;
    e->refused = 0;
}

void drifter_ekf_estimate(const drifter_ekf *e, drifter_real out[4])
{
    drifter_real static_neutral = neutral(e, drifter_py_max(e->x[D_], DR(0.0)));
    out[0] = e->x[D_];
    out[1] = e->x[V_];
    out[2] = e->x[U_];
    drifter_ekf_shifted(e->kind->model, e->x, &static_neutral, &out[3]); /* with the water's push */
}

void drifter_ekf_update(drifter_ekf *e, drifter_real t, drifter_real depth, drifter_real actuator,
                        drifter_real held, drifter_real x_hat[3])
{
    drifter_real est[4];
    /* A reading that is not finite is missing (base._reading). */
    depth = DR_ISFINITE(depth) ? depth : DR_NAN;
    actuator = DR_ISFINITE(actuator) ? actuator : DR_NAN;
    if (!(DR_ISFINITE(t) && DR_ISFINITE(held)) || (e->started && !(t - e->t > DR(0.0)))) {
        e->refused += 1;
    } else {
        if (!e->started) {
            start(e, depth, actuator);
        } else {
            e->log_likelihood = DR(0.0);
            if (predict(e, t - e->t, held)) {
                if (!DR_ISNAN(depth))
                    fuse(e, 0, D_, depth);
                if (!DR_ISNAN(actuator))
                    fuse(e, 1, U_, actuator);
            } else {
                /* A diverged filter starts again from its prior at these readings. */
                e->restarts += 1;
                start(e, depth, actuator);
            }
        }
        e->t = t;
        e->started = 1;
    }
    if (x_hat != NULL) {
        drifter_ekf_estimate(e, est);
        drifter_ekf_x_hat(est, x_hat);
    }
}

void drifter_ekf_x_hat(const drifter_real estimate[4], drifter_real x_hat[3])
{
    x_hat[0] = drifter_py_max(estimate[0], DR(0.0));
    x_hat[1] = estimate[1];
    x_hat[2] = estimate[2] - estimate[3];
}

drifter_real drifter_ekf_neutral_point(const drifter_ekf *e, drifter_real depth)
{
    return neutral(e, depth);
}

/* EKF._std: the standard deviation of grad . x, grad = d(u - b - c eta)/dx (or without u), as
 * Python's (grad @ P) @ grad; its zero terms are exact, so in still water it is the variance
 * of u - b, (P[2][2] - P[3][2]) - (P[2][3] - P[3][3]). */
static drifter_real std_of(const drifter_ekf *e, int actuator)
{
    const drifter_ekf_kind *kind = e->kind;
    drifter_real grad[N_], var = DR(0.0);
    int i, j;
    for (i = 0; i < kind->n; i++)
        grad[i] = DR(0.0);
    grad[U_] = actuator ? DR(1.0) : DR(0.0);
    grad[B_] = DR(-1.0);
#if DRIFTER_EKF_NMAX > Q_ /* a filter with the waves */
    if (kind->heave >= 0) { /* the push c eta, eta = -q / omega */
        grad[kind->heave] = e->x[Q_] / omega(e);
        grad[Q_] = e->x[kind->heave] / omega(e);
    }
#endif
    for (j = 0; j < kind->n; j++) {
        drifter_real row = DR(0.0);
        for (i = 0; i < kind->n; i++)
            row += grad[i] * e->P[i][j];
        var += row * grad[j];
    }
    return DR_SQRT(drifter_py_max(var, DR(0.0)));
}

drifter_real drifter_ekf_net_std(const drifter_ekf *e)
{
    return std_of(e, 1);
}

drifter_real drifter_ekf_neutral_std(const drifter_ekf *e)
{
    return std_of(e, 0);
}

void drifter_ekf_water(const drifter_ekf *e, drifter_real out[6])
{
#if DRIFTER_EKF_NMAX > W_ /* a filter with the water */
    const drifter_ekf_kind *kind = e->kind;
#else
    (void)e;
#endif
    out[0] = out[1] = out[3] = out[5] = DR(0.0);
    out[2] = DR(1.0);
    out[4] = DR_INF;
#if DRIFTER_EKF_NMAX > W_ /* a filter with the water */
    if (kind->water == DRIFTER_EKF_OU) {
        out[0] = e->x[W_];
        out[4] = DR(DRIFTER_EKF_WATER_CORRELATION);
        out[5] = kind->water_std;
    }
#endif
#if DRIFTER_EKF_NMAX > Q_ /* a filter with the waves */
    if (kind->water == DRIFTER_EKF_WAVES) {
        out[0] = e->x[W_];
        out[1] = e->x[Q_];
        out[2] = omega(e);
        out[3] = kind->heave >= 0 ? e->x[kind->heave] : DR(0.0);
    }
#endif
}
