/* drifter_rate_mpc: the rate-mpc controller (drifter.controllers.rate_mpc.RateMPC) in C.
 *
 * The decision is the actuator's rate over each interval of the horizon (DRIFTER_RATE_MPC_N
 * intervals: DRIFTER_RATE_MPC_HORIZON of dt, then DRIFTER_RATE_MPC_COARSE of coarse_dt);
 * each step linearises the drag along the previous prediction, condenses the prediction
 * to d = d_c + G w and solves one QP in the rates and an overshoot slack (drifter_qpb,
 * warm-started from the last solve's working set).
 * The online estimator (device rates, optionally the mechanics) is part of the state.
 * A failed solve holds the actuator, counts the failure and drops the prediction, as the
 * Python controller's failure policy does.
 *
 * The state works in net actuator units (measured from the neutral point). Every
 * parameter and option is a constant of drifter_config.h (drifter.embedded._rate_mpc).
 *
 * Input the Python controller refuses (a non-finite time or reading, a setpoint outside
 * [0, max_depth]) makes drifter_controller_step return NaN and leaves the state as it was. */
#ifndef DRIFTER_RATE_MPC_H
#define DRIFTER_RATE_MPC_H

#include "drifter_common.h"
#include "drifter_qp.h"

#define DRIFTER_RATE_MPC_NZ (DRIFTER_RATE_MPC_N + 1)
/* Constraints: the NZ variable bounds, N overshoot rows, N end-stop rows. */
#define DRIFTER_RATE_MPC_NC (DRIFTER_RATE_MPC_NZ + 2 * DRIFTER_RATE_MPC_N)
/* The rows' storage: overshoot row j holds j + 2 entries, the end-stop rows share one of NZ. */
#define DRIFTER_RATE_MPC_ROWS (DRIFTER_RATE_MPC_N * (DRIFTER_RATE_MPC_N + 3) / 2 + DRIFTER_RATE_MPC_NZ)

#if DRIFTER_QP_NMAX < DRIFTER_RATE_MPC_NZ || DRIFTER_QP_MMAX < 2 * DRIFTER_RATE_MPC_N
#error "the QP workspace is too small for rate-mpc (DRIFTER_QP_NMAX >= N + 1, DRIFTER_QP_MMAX >= 2 N)"
#endif

/* The online estimator (drifter.controllers.rate_learning.OnlineEstimator). */
typedef struct {
    drifter_real theta[2];      /* beta and kappa over their model values */
    drifter_real P[4];          /* RLS covariance, row-major */
    drifter_real scale[2];      /* known device rate / model rate: [pump, valve] */
    int verified[2];            /* [pump, valve] */
    int samples[2];             /* full-rate samples measured, up to RATE_MEMORY: [pump, valve] */
} drifter_rate_estimator;

/* All of the controller's state (the caller owns it). The QP's variables are ordered
   z = [s, w_0 .. w_{N-1}] (the slack first, so that every row is a leading part of z). */
typedef struct {
    /* The QP's workspace and the prediction's scratch that only the building of the QP uses
       (the workspace holds nothing from one solve to the next but its outputs, state, which
       is copied out before the next prediction). */
    union {
        drifter_qpb qp;
        struct {
            /* The cost's G'QG by the adjoint recursion: y_i (3 per interval). */
            drifter_real y[3 * DRIFTER_RATE_MPC_N];
            drifter_real chi0[DRIFTER_RATE_MPC_N], sd[DRIFTER_RATE_MPC_N], vrow[DRIFTER_RATE_MPC_N];
            drifter_real v_lin[DRIFTER_RATE_MPC_N], w_lin[DRIFTER_RATE_MPC_N];
        } pre;
    } work;
    drifter_rate_estimator est;
    /* The prediction model in use (MechanicsModel). */
    drifter_real beta, kappa, pump_rate, valve_scale;
    /* The last plan and its prediction (the next step's linearisation). */
    drifter_real w[DRIFTER_RATE_MPC_N];
    drifter_real d_pred[DRIFTER_RATE_MPC_N];
    drifter_real v_pred[DRIFTER_RATE_MPC_N];
    int have_pred;
    /* The working set of the last solve (the next solve's start); have_start 0: none. */
    int start[DRIFTER_RATE_MPC_NC];
    int have_start, start_rows;
    /* The setpoint the overshoot bound was set for. */
    drifter_real r;
    int have_r;
    drifter_real dir, step_size;
    /* The previous sample: (t, x, u_c). */
    drifter_real last_t, last_x[3], last_u;
    int have_last;
    int failures;
    /* The horizon's grid: interval lengths and node times. */
    drifter_real h[DRIFTER_RATE_MPC_N], tn[DRIFTER_RATE_MPC_N];
    /* One step's prediction, d = d_c + G w and v = v_c + V w: per interval E = exp(-alpha h),
       psi0 and sv (V's recursion); the rest of it (chi0, sd, the last row of V, the linearisation)
       is in work.pre. */
    drifter_real E[DRIFTER_RATE_MPC_N], psi0[DRIFTER_RATE_MPC_N], sv[DRIFTER_RATE_MPC_N];
    drifter_real d_c[DRIFTER_RATE_MPC_N], v_c[DRIFTER_RATE_MPC_N];
    /* The QP: H packed (lower triangle by rows), f, and the rows: overshoot row j is
       [-1, dir G[j][0 .. j]] (G, the depth prediction's matrix, is lower triangular and is
       built in place: dir = +-1, so G = dir row exactly), the end-stop row j the first j + 2
       entries of [0, h_0 .. h_{N-1}]. */
    drifter_real H[DRIFTER_RATE_MPC_NZ * (DRIFTER_RATE_MPC_NZ + 1) / 2];
    drifter_real f[DRIFTER_RATE_MPC_NZ];
    drifter_real rows[DRIFTER_RATE_MPC_ROWS];
    int row_start[2 * DRIFTER_RATE_MPC_N], row_len[2 * DRIFTER_RATE_MPC_N];
    drifter_real lower[DRIFTER_RATE_MPC_NC];
    drifter_real upper[DRIFTER_RATE_MPC_NC];
    drifter_real z[DRIFTER_RATE_MPC_NZ];
    drifter_real slack;          /* of the last solve (NaN when it failed) */
    int qp_status;               /* of the last solve */
} drifter_controller;

void drifter_controller_init(drifter_controller *c);          /* = reset() */
/* = Python controller.step(t, x, r): x = [depth, velocity, net actuator], returns the target in net units */
drifter_real drifter_controller_step(drifter_controller *c, drifter_real t, const drifter_real x[3],
                                     drifter_real r);
int drifter_controller_changed(const drifter_controller *c);  /* = getattr(controller, "changed", True) */
void drifter_controller_restart(drifter_controller *c);       /* = controller.restart() */
/* = controller.reframe(shift): the state's origin moved by shift [unit] since the last step. */
void drifter_controller_reframe(drifter_controller *c, drifter_real shift);
int drifter_controller_failures(const drifter_controller *c); /* = solver_failures */

#endif /* DRIFTER_RATE_MPC_H */
