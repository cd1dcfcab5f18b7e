/* drifter_mccmpc: the MCCMPC controller (drifter.controllers.mccmpc.MCCMPC, default reading).
 *
 * Each step linearizes the two-input smooth model at the measured actuator output, discretizes
 * its idle, valve and pump branches by exact zero-order hold, predicts the depth over
 * DRIFTER_MCCMPC_NP samples, and solves three problems over DRIFTER_MCCMPC_NC moves: a) the
 * pump moves (a QP), b) the valve moves (a QP), c) both idle (no freedom). The case of least
 * cost gives the actuator target; a move below DRIFTER_MCCMPC_MIN_MOVE holds the actuator, and
 * a failed QP holds it too (counted in drifter_controller_failures).
 *
 * Constants (drifter_config.h): DRIFTER_MCCMPC_NP, _DESCENT_FACTOR, _NC, _DT, _R, _KS, _MIN_MOVE,
 * _RATE_MARGIN
 * (the options) and the drifter's DRIFTER_MCCMPC_M, _K, _K_UF, _K_P, _K_PQ, _K_DP, _DP0, _U_MIN,
 * _U_MAX, _MAX_DEPTH; DRIFTER_QP_NMAX and DRIFTER_QP_MMAX at least DRIFTER_MCCMPC_NC.
 *
 * No dynamic memory, no global state: everything lives in the caller's drifter_controller,
 * the large matrices included (the stack holds a few scalars and 4 x 4 matrices). */
#ifndef DRIFTER_MCCMPC_H
#define DRIFTER_MCCMPC_H

#include "drifter_common.h"
#include "drifter_qp.h"

#if DRIFTER_QP_NMAX < DRIFTER_MCCMPC_NC || DRIFTER_QP_MMAX < DRIFTER_MCCMPC_NC
#error "DRIFTER_QP_NMAX and DRIFTER_QP_MMAX must be at least DRIFTER_MCCMPC_NC"
#endif

#define DRIFTER_MCCMPC_S 4 /* states of the incremental, output-augmented model */

typedef struct {
    drifter_qpb qp;                                  /* the QP solver's workspace (cases a, b) */
    int start[2][2 * DRIFTER_MCCMPC_NC];             /* cases a, b: the last working set (a start) */
    int warm[2];                                     /* start[i] holds one */
    drifter_real x_prev[3];                          /* the previous step's (clamped) state */
    int has_prev;                                    /* x_prev holds a state */
    int failures;                                    /* solver failures since init */
    /* One step's problem (kept here, not on the stack, for the MCU). */
    drifter_real K[DRIFTER_MCCMPC_NP + 1][DRIFTER_MCCMPC_S]; /* output rows C A^i of a branch */
    drifter_real e0[DRIFTER_MCCMPC_NP];              /* Rs - F xi: free response's tracking error */
    drifter_real h[2][DRIFTER_MCCMPC_NP];            /* impulse responses: valve, pump branch */
    drifter_real rate_up, rate_down, weight;         /* move bounds [unit], move weight [m^2/unit^2] */
    drifter_real lightest;                           /* the lightest position a step may plan [unit] */
    int np;                                          /* the step's prediction horizon [samples] */
    /* One case's QP. */
    drifter_real H[DRIFTER_MCCMPC_NC * (DRIFTER_MCCMPC_NC + 1) / 2]; /* lower triangle, row by row */
    drifter_real f[DRIFTER_MCCMPC_NC];
    /* The position rows (cumulative sums of the moves): row i is the first i + 1 of these ones. */
    drifter_real ones[DRIFTER_MCCMPC_NC];
    int row_start[DRIFTER_MCCMPC_NC], row_len[DRIFTER_MCCMPC_NC];
    drifter_real lower[2 * DRIFTER_MCCMPC_NC];
    drifter_real upper[2 * DRIFTER_MCCMPC_NC];
    drifter_real z[DRIFTER_MCCMPC_NC];
    drifter_real work[DRIFTER_MCCMPC_NC];
    drifter_real cost[3];                            /* of cases a, b, c at the last step */
    int last_case;                                   /* 0 a, 1 b, 2 c at the last step */
} drifter_controller;

/* = MCCMPC.reset(): no previous state, no failures. */
void drifter_controller_init(drifter_controller *c);
/* = MCCMPC.step(t, x, r): x = [depth m, velocity m/s, net actuator unit], r the setpoint [m];
 * returns the actuator target [net unit] within the end stops. A depth above the surface is
 * taken as the surface and an actuator beyond an end stop as the stop. What the Python refuses
 * with a ValueError (a non-finite t or x, r outside [0, max_depth]) holds the actuator reading
 * within the end stops (0, the neutral point, if that reading is not finite), counts a failure
 * and leaves the memory as it was. */
drifter_real drifter_controller_step(drifter_controller *c, drifter_real t, const drifter_real x[3],
                                     drifter_real r);
/* = getattr(controller, "changed", True): MCCMPC has no `changed`, so always 1. */
int drifter_controller_changed(const drifter_controller *c);
/* = MCCMPC.restart(): drops the QPs' warm starts. */
void drifter_controller_restart(drifter_controller *c);
/* = MCCMPC.reframe(shift): MCCMPC remembers no actuator value, so nothing. */
void drifter_controller_reframe(drifter_controller *c, drifter_real shift);
/* = solver_failures: steps that held because a QP failed (or the input was refused). */
int drifter_controller_failures(const drifter_controller *c);

#endif /* DRIFTER_MCCMPC_H */
