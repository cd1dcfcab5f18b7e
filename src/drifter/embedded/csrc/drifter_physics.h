/* drifter_physics: the laws several parts of the pilot share (drifter.physics, drifter.planner).
 *
 * Each law takes its coefficients as arguments, so every part calls it with its own constants
 * of drifter_config.h (the parts are exported, and tested, one by one) and the formula, in
 * the Python's order of operations, is written once. Only static inline functions and types:
 * a part includes this header in its .c (not in its public header), and each translation
 * unit has its own copy, so there is no state and nothing to link. */
#ifndef DRIFTER_PHYSICS_H
#define DRIFTER_PHYSICS_H

#include "drifter_common.h"

/* Python's max(a, b): b only when b > a (a on a tie or a NaN, unlike fmax). */
static inline drifter_real drifter_py_max(drifter_real a, drifter_real b) { return b > a ? b : a; }

/* Python's min(a, b): b only when b < a (a on a tie or a NaN, unlike fmin). */
static inline drifter_real drifter_py_min(drifter_real a, drifter_real b) { return b < a ? b : a; }

/* drifter.physics.valve_rate: the valve's flow f(d) = k_pq sqrt(max(0, k_dp d + dp0)) [unit/s]
 * at depth d [m], k_pq [unit/s/sqrt(MPa)], k_dp [MPa/m], dp0 [MPa]. A NaN pressure difference
 * is no flow, as the Python's `q if q > floor else floor` has it. */
static inline drifter_real drifter_valve_rate(drifter_real depth, drifter_real k_pq, drifter_real k_dp,
                                              drifter_real dp0)
{
    drifter_real q = k_dp * depth + dp0;
    return k_pq * DR_SQRT(q > DR(0.0) ? q : DR(0.0));
}

/* The devices' constants drifter_safe_move reads (DrifterParams' names). */
typedef struct {
    drifter_real k_p;          /* pump rate [unit/s] */
    drifter_real pump_min_on;  /* the pump's shortest run [s] */
    drifter_real k_pq;         /* valve_rate's coefficients */
    drifter_real k_dp;
    drifter_real dp0;
    drifter_real valve_min_on; /* the valve's shortest opening [s] */
} drifter_devices;

/* drifter.planner.safe_move: the smallest move [unit] of the device that makes `move` (its
 * sign: down, the pump; up, the valve) at `depth` [m]: `factor` times its shortest pulse,
 * at least `smallest`. */
static inline drifter_real drifter_safe_move(const drifter_devices *dev, drifter_real move,
                                             drifter_real depth, drifter_real factor, drifter_real smallest)
{
    drifter_real pulse;
    if (move < DR(0.0)) {
        pulse = dev->k_p * dev->pump_min_on;
    } else {
        pulse = drifter_valve_rate(drifter_py_max(depth, DR(0.0)), dev->k_pq, dev->k_dp, dev->dp0)
                * dev->valve_min_on;
    }
    return drifter_py_max(factor * pulse, smallest);
}

#endif /* DRIFTER_PHYSICS_H */
