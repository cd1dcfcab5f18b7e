/* drifter_ekf: the pilot's estimator, the extended Kalman filter of drifter.estimators.ekf.EKF
 * in still water (option water = "none") or with the water's velocity as an Ornstein-Uhlenbeck
 * state ("ou"), without the air or mechanics states.
 *
 * State [d, v, u, b] (with "ou" also w): depth [m], velocity [m/s, down], the actuator as the
 * flow sensor reads it [unit], the neutral offset at the surface [unit], the water's velocity
 * [m/s, down]. The mean moves by the drifter's model
 * (quadratic drag, the actuator's law over the sample, the depth force of trapped air and a
 * compressible hull, the surface as a floor), integrated by RK4 in sub-steps of at most
 * DRIFTER_EKF_MAX_SUBSTEP s; the covariance by the finite-difference Jacobian of that step.
 * Each reading is fused by a scalar update after innovation gating, as in Python, with the
 * covariance updated in Joseph form and kept symmetric (robust in single precision).
 *
 * Parameters and options are the DRIFTER_EKF_* macros of the generated drifter_config.h
 * (drifter.embedded._ekf.constants). The caller owns the struct; nothing else holds state.
 */
#ifndef DRIFTER_EKF_H
#define DRIFTER_EKF_H

#include "drifter_common.h"

/* The number of filter states, DRIFTER_EKF_N, is drifter_config.h's: 4, or 5 with the water's velocity. */

/* The Jacobian's differences: Python's, of the step's end states over the bumps, in double
 * precision (DRIFTER_EKF_INCREMENTS 0); in single, of the step's increments over the bumps as
 * realised (1), the same derivative in exact arithmetic. Float cannot resolve Python's: a drifter
 * at 100 m has a depth spacing of 8e-6 m, about the 1e-5 m/s bump of the velocity moves it in a
 * second. The bumps stay Python's: larger ones measured closer in a dive, but they change the
 * derivative at the surface's floor, and with it which readings the gate rejects. */
#ifndef DRIFTER_EKF_INCREMENTS
#ifdef DRIFTER_SINGLE
#define DRIFTER_EKF_INCREMENTS 1
#else
#define DRIFTER_EKF_INCREMENTS 0
#endif
#endif

typedef struct {
    drifter_real x[DRIFTER_EKF_N];                 /* the mean [d, v, u, b(, w)] */
    drifter_real P[DRIFTER_EKF_N][DRIFTER_EKF_N];  /* its covariance (symmetric) */
    drifter_real t;                                /* time of the last update [s] */
    drifter_real held;                             /* the target of the last interval; NaN before one */
    drifter_real log_likelihood;                   /* log density of the last depth reading (0: none) */
    int started;                                   /* 0 until the first update */
    int streak[2];                                 /* consecutive rejections: depth, actuator */
    long rejected;                                 /* readings rejected by the gate */
    long restarts;                                 /* restarts from the prior (a diverged filter) */
    long refused;                                  /* updates refused: t or held not finite, t not increasing */
} drifter_ekf;

/* Forget everything: the next update starts from the prior (Python reset()). */
void drifter_ekf_init(drifter_ekf *e);

/* Fuse the readings at time t [s] (depth [m], actuator [unit]; NaN or infinite: missing) with
 * `held`, the target held over the interval that ended at t (at the first update: the actuator
 * reading); write x_hat = [depth >= 0, velocity, actuator less the neutral point]. Python raises
 * on a t or held that is not finite, or a t not after the last; here such an update is refused
 * (counted in `refused`, the state unchanged) and x_hat is that of the state as it is. */
void drifter_ekf_update(drifter_ekf *e, drifter_real t, drifter_real depth, drifter_real actuator,
                        drifter_real held, drifter_real x_hat[3]);

/* (depth, velocity, actuator (absolute), neutral point at the estimated depth) (Python estimate()). */
void drifter_ekf_estimate(const drifter_ekf *e, drifter_real out[4]);

/* The estimated static neutral point [unit] at `depth` [m]. */
drifter_real drifter_ekf_neutral_point(const drifter_ekf *e, drifter_real depth);

/* Standard deviation [unit] of the net actuator (actuator less neutral offset). */
drifter_real drifter_ekf_net_std(const drifter_ekf *e);
/* EKF.neutral_std: the neutral point's standard deviation [unit] (the net's less the actuator's). */
drifter_real drifter_ekf_neutral_std(const drifter_ekf *e);

#endif /* DRIFTER_EKF_H */
