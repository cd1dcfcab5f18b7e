/* drifter: the hold planner (drifter.planner.HoldPlanner), in still and in moving water.
 *
 * Moves planned against the forecast of the estimator's model, so that a hold costs few
 * starts: every move a safe one, the actuator left as it is while it holds the band, single
 * moves and pulses forecast at the neutral point's estimate and one standard deviation either
 * side, the plan kept the one with the longest hold per start in the worst of the three. The
 * forecast carries the water's motion as the waves EKF (water = "waves" with the heave)
 * forecasts it: the water's velocity, its rate and the push of the isopycnals' heave, an
 * oscillation at the waves' frequency; while that forecast moves, the band is
 * DRIFTER_PLANNER_MOVING_BAND, the settings are about the neutral point as the push moves it,
 * and the best plan's setting is searched again on a finer grid (HoldPlanner._refine). Still
 * water is the forecast of zero (water_w = water_q = heave = 0). With a starts budget
 * (DRIFTER_PLANNER_BUDGET) a factor on the water's band adapts at each sample to the rate of
 * the hold's last DRIFTER_PLANNER_COUNT starts (within DRIFTER_PLANNER_WINDOW s) and the time
 * since the last of them.
 *
 * All the working memory (the plans, the ring of start times) lives in drifter_planner,
 * sized by the macros of drifter_config.h: nothing is allocated and nothing large is on the
 * stack; the water's forecast along the horizon is computed as the forecast goes, not stored. */
#ifndef DRIFTER_PLANNER_H
#define DRIFTER_PLANNER_H

#include "drifter_common.h"

/* What the planner forecasts from: the estimator's state at one sample.
 *
 * The water's forecast is that of the waves EKF (drifter.estimators.ekf, water = "waves" with
 * the heave; its full state's W, WQ, OMEGA and HEAVE), tau [s] ahead:
 *     w(tau)     = water_w cos(omega tau) + water_q sin(omega tau)            [m/s, down]
 *     dw(tau)    = omega (water_q cos(omega tau) - water_w sin(omega tau))    [m/s^2]
 *     push(tau)  = -heave (water_q cos(omega tau) - water_w sin(omega tau)) / omega   [unit]
 * (the push: the shift of the neutral point by the isopycnals' heave). Still water is
 * water_w = water_q = heave = 0 with any omega > 0 (1, say): every forecast is zero, and the
 * planner is the still-water one to the bit. The water moves when w(0), dw(0) or push(0) is
 * not 0 (HoldPlanner's _moving). */
typedef struct {
    drifter_real depth;       /* estimated depth [m], >= 0 */
    drifter_real velocity;    /* estimated velocity [m/s, positive down] */
    drifter_real actuator;    /* estimated actuator [unit] (absolute) */
    drifter_real neutral;     /* estimated static neutral point [unit] at depth */
    drifter_real slope;       /* its change with depth [unit/m] */
    drifter_real neutral_std; /* std [unit] of the net actuator */
    drifter_real return_std;  /* std [unit] of the neutral point alone: a pulse's return's */
    drifter_real water_w;     /* the water's velocity now [m/s, positive down] (the EKF's W) */
    drifter_real water_q;     /* its quadrature now [m/s]: dw/dt / omega (the EKF's WQ) */
    drifter_real omega;       /* the waves' angular frequency [rad/s], > 0 (the EKF's OMEGA) */
    drifter_real heave;       /* the push per metre of the waves' heave [unit/m] (the EKF's HEAVE) */
    /* "ou" water: its velocity forecast decays as exp(-tau / correlation) [s] (infinite: it does not),
     * with no turn (water_q = heave = 0); random_std [m/s]: the std of its random part (0: none),
     * whose spread the forecast's band allows for (Forecast.random_std, .random_correlation). */
    drifter_real correlation;
    drifter_real random_std;
} drifter_forecast;

/* A hold in samples (at most DRIFTER_PLANNER_STEPS) and a plan's index: the narrowest type that
 * holds them, as there is one per plan. */
#if DRIFTER_PLANNER_STEPS < 32767 && DRIFTER_PLANNER_PLANS < 32767
typedef short drifter_planner_count;
#else
typedef int drifter_planner_count;
#endif

typedef struct {
    drifter_real band;   /* the current half-width [m] (the last sample's: the moving band in moving water) */
    drifter_real still_band; /* the band in still water [m] (a budget's factor aside) */
    drifter_real scale;  /* a budget's factor on the water's band (1 without one) */
    int engaged;         /* the planner holds */
    int has_r;           /* a setpoint has been seen */
    drifter_real r;      /* the setpoint of the current hold [m] */
    drifter_real since;  /* when the hold began [s] (NaN: none) */
    drifter_real pending; /* sign of a pulse's return due at the next sample (0: none) */
    int fresh;           /* a hold just began */
    /* The times [s] of the hold's last moves (at most DRIFTER_PLANNER_COUNT): a ring. */
    drifter_real ring[DRIFTER_PLANNER_RING];
    int ring_head, ring_count;
    /* held[n]: the hold [s] of n samples, the sum of n sample times as the Python adds them
     * (with a 1 s sample time that sum is n, and the table is not kept); strict: they increase
     * with n (as they do while the horizon is far from the precision). */
    drifter_real held[DRIFTER_PLANNER_UNIT_DT ? 1 : DRIFTER_PLANNER_STEPS + 1];
    int strict;
    int recover;         /* the most samples outside the band a forecast holds */
    int min_hold;        /* the fewest samples that hold min_hold s, and replan s */
    int replan;
    /* The plans of one sample: the settings a move may go to, the pulses' first targets (one
     * a kick); per plan its (second) target and its kick (-1: a single move), its nominal
     * hold [samples]; the best plans. */
    drifter_real targets[DRIFTER_PLANNER_NET_N];
    drifter_real kicks[2 * DRIFTER_PLANNER_KICKS_N];
    unsigned char target_of[DRIFTER_PLANNER_PLANS];
    signed char kick_of[DRIFTER_PLANNER_PLANS];
    drifter_planner_count nominal[DRIFTER_PLANNER_PLANS];
    drifter_planner_count top[DRIFTER_PLANNER_TOP];
} drifter_planner;

/* reset(): the initial band, no hold. */
void drifter_planner_init(drifter_planner *p);

/* engage(t, error, velocity, neutral_std, r, random_std): whether the planner holds at this sample. */
int drifter_planner_engage(drifter_planner *p, drifter_real t, drifter_real error, drifter_real velocity,
                           drifter_real neutral_std, drifter_real r, drifter_real random_std);

/* step(t, r, state, command): 1 and the new absolute actuator target [unit] in *target, or 0
 * to leave the actuator as it is (*target untouched). */
int drifter_planner_step(drifter_planner *p, drifter_real t, drifter_real r, const drifter_forecast *state,
                         drifter_real command, drifter_real *target);

#endif /* DRIFTER_PLANNER_H */
