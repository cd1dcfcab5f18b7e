/* drifter_rate_mpc: the rate-mpc controller (drifter.controllers.rate_mpc.RateMPC) in C.
 *
 * The decision is the actuator's rate over each interval of the horizon (DRIFTER_RATE_MPC_N
 * intervals: DRIFTER_RATE_MPC_HORIZON of dt, then DRIFTER_RATE_MPC_COARSE of coarse_dt);
 * each step linearises the drag along the previous prediction, condenses the prediction
 * to d = d_c + G w and solves one QP in the rates and an overshoot slack (drifter_qp).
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

#if DRIFTER_QP_NMAX < DRIFTER_RATE_MPC_NZ || DRIFTER_QP_MMAX < 2 * DRIFTER_RATE_MPC_N
#error "the QP workspace is too small for rate-mpc (DRIFTER_QP_NMAX >= N + 1, DRIFTER_QP_MMAX >= 2 N)"
#endif

/* The online estimator (drifter.controllers.rate_learning.OnlineEstimator). */
typedef struct {
    drifter_real theta[2];      /* beta and kappa over their model values */
    drifter_real P[4];          /* RLS covariance, row-major */
    drifter_real scale[2];      /* known device rate / model rate: [pump, valve] */
    int verified[2];            /* [pump, valve] */
} drifter_rate_estimator;

/* All of the controller's state (the caller owns it). */
typedef struct {
    drifter_qp qp;
    drifter_rate_estimator est;
    /* The prediction model in use (MechanicsModel). */
    drifter_real beta, kappa, pump_rate, valve_scale;
    /* The last plan and its prediction (the next step's linearisation). */
    drifter_real w[DRIFTER_RATE_MPC_N];
    drifter_real d_pred[DRIFTER_RATE_MPC_N];
    drifter_real v_pred[DRIFTER_RATE_MPC_N];
    int have_pred;
    /* The setpoint the overshoot bound was set for. */
    drifter_real r;
    int have_r;
    drifter_real dir, step_size;
    /* The previous sample: (t, x, u_c). */
    drifter_real last_t, last_x[3], last_u;
    int have_last;
    int failures;
    /* The horizon's grid: interval lengths, node times, depth-error weights. */
    drifter_real h[DRIFTER_RATE_MPC_N], tn[DRIFTER_RATE_MPC_N], weight[DRIFTER_RATE_MPC_N];
    /* Scratch of one step: the prediction y = c + G w (v_G row-major N x N) and the QP. */
    drifter_real d_c[DRIFTER_RATE_MPC_N], v_c[DRIFTER_RATE_MPC_N];
    drifter_real v_G[DRIFTER_RATE_MPC_N * DRIFTER_RATE_MPC_N];
    drifter_real lo[DRIFTER_RATE_MPC_N], hi[DRIFTER_RATE_MPC_N];
    drifter_real H[DRIFTER_RATE_MPC_NZ * DRIFTER_RATE_MPC_NZ];
    drifter_real f[DRIFTER_RATE_MPC_NZ];
    /* The QP's rows, N + 1 columns: the overshoot rows are dir d_G (the depth prediction's
       G is built in their place; dir = +-1, so d_G = dir A exactly), then the end stops. */
    drifter_real A[2 * DRIFTER_RATE_MPC_N * DRIFTER_RATE_MPC_NZ];
    drifter_real lower[DRIFTER_RATE_MPC_NZ + 2 * DRIFTER_RATE_MPC_N];
    drifter_real upper[DRIFTER_RATE_MPC_NZ + 2 * DRIFTER_RATE_MPC_N];
    drifter_real z[DRIFTER_RATE_MPC_NZ];
    /* Scratch of the linearisation and the prediction, here rather than on the stack. */
    drifter_real v_b[DRIFTER_RATE_MPC_N + 1], d_b[DRIFTER_RATE_MPC_N + 1];
    drifter_real v_lin[DRIFTER_RATE_MPC_N], w_lin[DRIFTER_RATE_MPC_N], w_new[DRIFTER_RATE_MPC_N];
    drifter_real alpha[DRIFTER_RATE_MPC_N], cdrag[DRIFTER_RATE_MPC_N], psi0[DRIFTER_RATE_MPC_N];
    drifter_real chi0[DRIFTER_RATE_MPC_N], sv[DRIFTER_RATE_MPC_N], sd[DRIFTER_RATE_MPC_N];
    drifter_real Fv[DRIFTER_RATE_MPC_N], Fd[DRIFTER_RATE_MPC_N], a[DRIFTER_RATE_MPC_N];
    drifter_real C[DRIFTER_RATE_MPC_N + 1];
    drifter_real slack;          /* of the last solve (NaN when it failed) */
    int qp_status;               /* of the last solve */
} drifter_controller;

void drifter_controller_init(drifter_controller *c);          /* = reset() */
/* = Python controller.step(t, x, r): x = [depth, velocity, net actuator], returns the target in net units */
drifter_real drifter_controller_step(drifter_controller *c, drifter_real t, const drifter_real x[3],
                                     drifter_real r);
int drifter_controller_changed(const drifter_controller *c);  /* = getattr(controller, "changed", True) */
void drifter_controller_restart(drifter_controller *c);       /* = controller.restart() */
int drifter_controller_failures(const drifter_controller *c); /* = solver_failures */

#endif /* DRIFTER_RATE_MPC_H */
