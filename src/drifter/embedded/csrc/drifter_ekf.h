/* drifter_ekf: the pilot's estimator, the extended Kalman filter of drifter.estimators.ekf.EKF
 * in still water (option water = "none"), with the water's velocity as an Ornstein-Uhlenbeck
 * state ("ou"), or with internal waves ("waves": an oscillator, with or without the isopycnals'
 * heave and the waves' frequency as states), without the air or mechanics states.
 *
 * State [d, v, u, b, ...]: depth [m], velocity [m/s, down], the actuator as the flow sensor
 * reads it [unit], the neutral offset at the surface [unit]; with "ou" the water's velocity w
 * [m/s, down]; with "waves" w and its quadrature q [m/s], then the heave's push per metre
 * [unit/m] and the waves' frequency [rad/s] where they are states. A filter's water model and
 * prior are its kind (drifter_ekf_kind): the generated drifter_ekf_model.c holds one per filter
 * of the pilot (a bank runs several, drifter_bank.h). The mean moves by the drifter's model
 * (quadratic drag, the actuator's law over the sample, the depth force of trapped air and a
 * compressible hull, the surface as a floor), integrated by RK4 in sub-steps of at most
 * DRIFTER_EKF_MAX_SUBSTEP s; the covariance by the finite-difference Jacobian of that step.
 * Each reading is fused by a scalar update after innovation gating, as in Python, with the
 * covariance updated as Python updates it (in single precision in Joseph form and kept
 * symmetric, which is robust in float).
 *
 * Parameters and options are the DRIFTER_EKF_* macros of the generated drifter_config.h
 * (drifter.embedded._ekf.constants). The caller owns the struct; nothing else holds state.
 */
#ifndef DRIFTER_EKF_H
#define DRIFTER_EKF_H

#include <stddef.h>

#include "drifter_common.h"

/* DRIFTER_EKF_NMAX, drifter_config.h's, is the most states of the pilot's filters (4 in still water). */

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

/* Water models of a kind. */
#define DRIFTER_EKF_STILL 0
#define DRIFTER_EKF_OU 1
#define DRIFTER_EKF_WAVES 2

/* A filter's kind: its water model, its states and its prior (a constant of drifter_ekf_model.c). */
typedef struct {
    int model;   /* which generated model step (drifter_ekf_model.h's drifter_ekf_move etc.) */
    int n;       /* filter states */
    int water;   /* DRIFTER_EKF_STILL, _OU or _WAVES */
    int heave;   /* index of the heave's push per metre [unit/m], or -1 */
    int omega;   /* index of the waves' frequency [rad/s], or -1 (then omega0) */
    drifter_real omega0;                      /* the prior frequency [rad/s] */
    drifter_real omega_low, omega_high;       /* the frequency state's bounds [rad/s] */
    drifter_real water_var;                   /* "ou": the water's stationary variance [m^2/s^2] */
    drifter_real water_std;                   /* "ou": its std [m/s], the random water's (else 0) */
    drifter_real mean[DRIFTER_EKF_NMAX];      /* the prior */
    drifter_real var[DRIFTER_EKF_NMAX];
    drifter_real drift[DRIFTER_EKF_NMAX];     /* random walks of the extra states [unit^2/s] */
    drifter_real steps[DRIFTER_EKF_NMAX];     /* the Jacobian's bumps */
    int moved[DRIFTER_EKF_NMAX];              /* the states the model step moves */
    int moving[DRIFTER_EKF_NMAX];             /* the states the actuator's move depends on */
} drifter_ekf_kind;

typedef struct {
    const drifter_ekf_kind *kind;                        /* its water model and prior */
    drifter_real x[DRIFTER_EKF_NMAX];                    /* the mean [d, v, u, b, ...] */
    drifter_real P[DRIFTER_EKF_NMAX][DRIFTER_EKF_NMAX];  /* its covariance (symmetric) */
    drifter_real t;                                /* time of the last update [s] */
    drifter_real held;                             /* the target of the last interval; NaN before one */
    drifter_real log_likelihood;                   /* log density of the last depth reading (0: none) */
    int started;                                   /* 0 until the first update */
    int streak[2];                                 /* consecutive rejections: depth, actuator */
    long rejected;                                 /* readings rejected by the gate */
    long restarts;                                 /* restarts from the prior (a diverged filter) */
    long refused;                                  /* updates refused: t or held not finite, t not increasing */
} drifter_ekf;

/* The kinds of the pilot's filters (drifter_ekf_model.c), DRIFTER_EKF_KINDS of them. */
extern const drifter_ekf_kind drifter_ekf_kinds[DRIFTER_EKF_KINDS];

/* Forget everything: the next update starts from the prior (Python reset()); `kind` indexes
 * drifter_ekf_kinds. */
void drifter_ekf_init(drifter_ekf *e, int kind);

/* Fuse the readings at time t [s] (depth [m], actuator [unit]; NaN or infinite: missing) with
 * `held`, the target held over the interval that ended at t (at the first update: the actuator
 * reading); write x_hat = [depth >= 0, velocity, actuator less the neutral point] (none where
 * x_hat is NULL). Python raises
 * on a t or held that is not finite, or a t not after the last; here such an update is refused
 * (counted in `refused`, the state unchanged) and x_hat is that of the state as it is. */
void drifter_ekf_update(drifter_ekf *e, drifter_real t, drifter_real depth, drifter_real actuator,
                        drifter_real held, drifter_real x_hat[3]);

/* (depth, velocity, actuator (absolute), neutral point at the estimated depth) (Python estimate()). */
void drifter_ekf_estimate(const drifter_ekf *e, drifter_real out[4]);

/* Estimator.x_hat of an estimate: [depth >= 0, velocity, actuator less the neutral point]. */
void drifter_ekf_x_hat(const drifter_real estimate[4], drifter_real x_hat[3]);

/* The estimated static neutral point [unit] at `depth` [m]. */
drifter_real drifter_ekf_neutral_point(const drifter_ekf *e, drifter_real depth);

/* Standard deviation [unit] of the net actuator (actuator less neutral point and push). */
drifter_real drifter_ekf_net_std(const drifter_ekf *e);
/* EKF.neutral_std: the neutral point's standard deviation [unit] (the net's less the actuator's). */
drifter_real drifter_ekf_neutral_std(const drifter_ekf *e);

/* The water's forecast (EKF._water, EKF._push): with water = "waves" w(tau) = w cos(omega tau) +
 * q sin(omega tau) [m/s], the push c eta = -c (q cos(omega tau) - w sin(omega tau)) / omega
 * [unit]; with "ou" w(tau) = w exp(-tau / correlation). out = [w, q, omega, c, correlation, std]:
 * c = 0 without the heave, correlation the decay time of the water's velocity [s] (infinite:
 * none) and std the random water's std [m/s] (EKF.random_water; 0: none); still water
 * [0, 0, 1, 0, inf, 0], "ou" [w, 0, 1, 0, water_correlation, water_std]. */
void drifter_ekf_water(const drifter_ekf *e, drifter_real out[6]);

#endif /* DRIFTER_EKF_H */
