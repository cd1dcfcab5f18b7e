/* drifter: the hold planner (drifter.planner.HoldPlanner), in still and in moving water.
 *
 * A port of the Python, formula for formula and in the same order of operations, so that in
 * double precision its holds, its scores and so its choices are the Python's.
 *
 * In moving water (drifter_forecast's waves) the water's velocity, its rate and its push at
 * tau_j = h (j + 1/2) enter each sample j of a forecast as in HoldPlanner._errors, the band is
 * the moving band, the settings are about the neutral point as the push moves it (_centre), and
 * the best plan's setting is searched again on the finer grid of HoldPlanner._refine. The
 * water's velocity w and quadrature q (w - i q = (W - i Q) exp(i omega tau), EKF._water) are
 * carried along each forecast by the angle-addition recurrence, turned by omega h from one
 * sample to the next from tau_0 = h / 2 (four trigonometric calls a sample, none in a forecast,
 * no table of the horizon in memory), its rate is omega q and its push -heave q / omega a product
 * by -heave / omega: the forecasts differ from NumPy's by rounding, about 1e-16 j relative at
 * sample j, far below what decides a hold. Still water (no velocity, rate or push now) is
 * forecast without them: a moving forecast's force changes at every sample, so the constant
 * force of a resting actuator (below) is still water's alone.
 *
 * The Python forecasts every plan at once (NumPy arrays); here each plan is forecast on its
 * own, which gives the same numbers: the plans' forecasts only meet in the loop's two early
 * exits (every plan lost: each plan here stops when it is lost, its hold no longer changing)
 * and in its "a device still runs" flag, whose skipped update leaves a resting actuator as it
 * is unless the valve passes no oil (then see plans_stop).
 *
 * The work is cut where the result cannot change, as the STM32F405 has no double-precision
 * FPU (every double operation is a call into the soft-float library):
 * - a hold is a count of samples: its seconds are the sum of that many sample times as the
 *   Python adds them (drifter_planner.held), so holds compare as their counts do;
 * - once the actuator rests on its second target (and the valve passes oil, so that the
 *   Python's update leaves it as it is) a forecast no longer runs the devices, and without a
 *   slope of the neutral point with depth its force is a constant; a run of a whole sample
 *   (at a sample time of 1 s) needs no division; a kick's pulses share their first sample;
 * - where the plans are forecast, a depth is told within the band (and the excursion, the
 *   release) by its bits against those of the depths whose error is (depths_within): the
 *   bits of numbers >= 0 order as the numbers do; 0.5 x is a change of x's exponent;
 * - the worst case of a plan (the least of its three holds) is forecast only as far as the
 *   least so far, and not at all for a plan whose score cannot beat the best one's even if
 *   its worst case held as long as its nominal forecast: the best plan is the Python's.
 *
 * NumPy's semantics are kept where they differ from C's: np.minimum / np.maximum / np.sign /
 * np.argmax propagate NaN, Python's min / max return their first argument unless the second
 * is strictly smaller / larger. The best plans are the first DRIFTER_PLANNER_TOP in the order
 * of a stable sort (equal keys in the order of the plans). */
#include "drifter_planner.h"
#include "drifter_physics.h"

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#if DRIFTER_PLANNER_FINE < 2 || DRIFTER_PLANNER_FINE > DRIFTER_PLANNER_NET_N \
    || 2 * DRIFTER_PLANNER_FINE > DRIFTER_PLANNER_TOP || 2 * DRIFTER_PLANNER_FINE > DRIFTER_PLANNER_PLANS
#error "the finer grid's plans must fit the settings, the best plans and the plans"
#endif

static const drifter_real planner_net[DRIFTER_PLANNER_NET_N] = DRIFTER_PLANNER_NET;
static const drifter_real planner_kicks[DRIFTER_PLANNER_KICKS_N] = DRIFTER_PLANNER_KICKS;

/* A forecast's hold, in samples, that is never reached (the "enough" of an uncut forecast). */
#define PLANNER_NEVER (DRIFTER_PLANNER_STEPS + 1)
/* The hold [s] of n samples (drifter_planner.held): with a sample time of 1 s the Python's sum
 * of n ones, n itself (exact: n is far below 2^24), so no table is kept. */
#if DRIFTER_PLANNER_UNIT_DT
#define HELD(p, n) ((void)(p), (drifter_real)(n))
#else
#define HELD(p, n) ((p)->held[n])
#endif

/* The bits of a drifter_real as a signed integer of its size. */
#ifdef DRIFTER_SINGLE
typedef int32_t planner_bits;
#else
typedef int64_t planner_bits;
#endif

/* -- NumPy's and Python's elementary functions ------------------------------------------- */

static drifter_real np_minimum(drifter_real a, drifter_real b) {
    return (DR_ISNAN(a) || a < b) ? a : b;
}

static drifter_real np_maximum(drifter_real a, drifter_real b) {
    return (DR_ISNAN(a) || a > b) ? a : b;
}

static drifter_real np_sign(drifter_real x) {
    if (x > DR(0.0)) {
        return DR(1.0);
    }
    if (x < DR(0.0)) {
        return DR(-1.0);
    }
    return x == DR(0.0) ? DR(0.0) : x;
}

/* The bits of x: for x >= 0 (+0, a positive number, +inf, a NaN without its sign) they order
 * as the numbers do, every NaN above +inf; a negative x (or -0) has them negative. */
static planner_bits bits_of(drifter_real x) {
    planner_bits b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static drifter_real real_of(planner_bits b) {
    drifter_real x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* The bits of a limit such that, for every e = |x| (NaN: a NaN without its sign), e <= limit is
 * bits_of(e) <= limit_bits(limit): -1 where nothing passes (a negative limit, NaN). */
static planner_bits limit_bits(drifter_real limit) {
    if (limit == DR(0.0)) {
        return 0;
    }
    return limit > DR(0.0) ? bits_of(limit) : -1;
}

/* 0.5 x, as the multiplication rounds it. In double precision, which the STM32F405 computes in
 * software, a normal x whose half is normal loses one in its exponent (exactly the product). */
static drifter_real half(drifter_real x) {
#ifdef DRIFTER_SINGLE
    return DR(0.5) * x;
#else
    const int exponent = (int)((bits_of(x) >> 52) & 0x7ff);
    if (exponent > 1 && exponent < 0x7ff) {
        return real_of(bits_of(x) - ((planner_bits)1 << 52));
    }
    return DR(0.5) * x;
#endif
}

/* -- the device ----------------------------------------------------------------------------- */

/* The planner's drifter. */
static const drifter_devices planner_devices = {
    DR(DRIFTER_PLANNER_K_P), DR(DRIFTER_PLANNER_PUMP_MIN_ON), DR(DRIFTER_PLANNER_K_PQ),
    DR(DRIFTER_PLANNER_K_DP), DR(DRIFTER_PLANNER_DP0), DR(DRIFTER_PLANNER_VALVE_MIN_ON)};

/* Valve flow rate f(d) [unit/s] at depth d (drifter.physics.valve_rate). */
static drifter_real valve_rate(drifter_real depth) {
    return drifter_valve_rate(depth, planner_devices.k_pq, planner_devices.k_dp, planner_devices.dp0);
}

/* drifter.planner.safe_move with the planner's pulse factor and smallest move. */
static drifter_real safe_move(drifter_real move, drifter_real depth) {
    return drifter_safe_move(&planner_devices, move, depth, DR(DRIFTER_PLANNER_PULSE_FACTOR),
                             DR(DRIFTER_PLANNER_SMALLEST_MOVE));
}

#if DRIFTER_PLANNER_DEFAULT_BAND
/* drifter.planner.default_band: CYCLE times the smallest kick's velocity, within BAND_RANGE. */
static drifter_real default_band(void) {
    drifter_real kick = DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M) * safe_move(DR(-1.0), DR(0.0))
                        * DR(DRIFTER_PLANNER_DT);
    return drifter_py_min(drifter_py_max(DR(DRIFTER_PLANNER_CYCLE) * kick, DR(DRIFTER_PLANNER_BAND_LOW)),
                  DR(DRIFTER_PLANNER_BAND_HIGH));
}
#endif

/* HoldPlanner._safe for one move, with the smallest safe moves down and up. */
static int is_safe(drifter_real move, drifter_real down, drifter_real up) {
    return move < DR(0.0) ? -move >= down : move >= up;
}

/* One sample of the actuator running toward `target` at the device's full rate: the new
 * actuator, and in *mean its mean over the sample (HoldPlanner._errors). */
static drifter_real actuator_step(drifter_real u, drifter_real target, drifter_real valve, drifter_real *mean) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT);
    const drifter_real gap = target - u;
    const planner_bits magnitude = bits_of(DR_FABS(gap));
    drifter_real rate, signed_rate, run, u_end;
    if (magnitude == 0 || magnitude > bits_of(DR_INF)) {
        /* A zero or NaN gap, as NumPy has it. */
        rate = gap < DR(0.0) ? DR(DRIFTER_PLANNER_K_P) : valve;
        run = np_minimum(DR_FABS(gap) / rate, h);
        u_end = u + np_sign(gap) * rate * run;
        *mean = u_end - (u_end - u) * run / (DR(2.0) * h);
        return u_end;
    }
    rate = bits_of(gap) < 0 ? DR(DRIFTER_PLANNER_K_P) : valve;
    /* np.sign(gap) rate: the rate or its negative, exactly. */
    signed_rate = bits_of(gap) < 0 ? -rate : rate;
#if DRIFTER_PLANNER_UNIT_DT
    /* A whole sample's run (|gap| / rate >= 1 = h, so the least of the two is h): the products
     * by the run are the numbers themselves, the mean's division a halving. */
    if (bits_of(rate) > 0 && DR_FABS(gap) >= rate) {
        u_end = u + signed_rate;
        *mean = u_end - half(u_end - u);
        return u_end;
    }
#endif
    run = np_minimum(DR_FABS(gap) / rate, h);
    u_end = u + signed_rate * run;
    *mean = u_end - (u_end - u) * run / (DR(2.0) * h);
    return u_end;
}

/* -- holds ---------------------------------------------------------------------------------- */

/* The fewest samples whose hold is at least `seconds` (PLANNER_NEVER: none within the horizon). */
static int samples_for(const drifter_planner *p, drifter_real seconds) {
    int n;
    for (n = 0; n <= DRIFTER_PLANNER_STEPS; ++n) {
        if (HELD(p, n) >= seconds) {
            return n;
        }
    }
    return PLANNER_NEVER;
}

/* The depths [m] whose error |d - r| is at most `limit` as the Python computes it: bits_of(d)
 * within [*low, *high], for every d >= 0 (and every NaN outside). fl(d - r) grows with d, so
 * they are the doubles from the least whose fl(d - r) >= -limit to the largest whose
 * fl(d - r) <= limit, found from r -+ limit a few doubles at a time. 0 where the interval is
 * not found so (a setpoint within `limit` of the surface, a limit that is not a number >= 0). */
static int depths_within(drifter_real r, drifter_real limit, planner_bits *low, planner_bits *high) {
    drifter_real x;
    planner_bits b;
    int k;
    if (!(DR_ISFINITE(r) && DR_ISFINITE(limit) && limit >= DR(0.0))) {
        return 0;
    }
    x = r - limit;
    if (!(x > DR(0.0))) {
        return 0;
    }
    b = bits_of(x);
    for (k = 0; k < 8 && !(real_of(b) - r >= -limit); ++k) {
        ++b;
    }
    for (; k < 8 && b > 1 && real_of(b - 1) - r >= -limit; ++k) {
        --b;
    }
    if (k == 8 || !(real_of(b) - r >= -limit) || real_of(b - 1) - r >= -limit) {
        return 0;
    }
    *low = b;
    b = bits_of(r + limit);
    for (k = 0; k < 8 && b > *low && !(real_of(b) - r <= limit); ++k) {
        --b;
    }
    for (; k < 8 && real_of(b + 1) - r <= limit; ++k) {
        ++b;
    }
    if (k == 8 || !(real_of(b) - r <= limit) || real_of(b + 1) - r <= limit) {
        return 0;
    }
    *high = b;
    return 1;
}

/* What the forecasts of one sample share: how the depth is told within the band, excursion
 * bands and the release, the valve, the slope. */
typedef struct {
    /* In the band, excursion bands, the release: bits_of(depth) within [low[i], high[i]], or
     * (direct 0) bits_of(|depth - r|) within [0, high[i]]. */
    int direct;
    planner_bits low[3], high[3];
    drifter_real valve;  /* the valve's rate at the depth [unit/s] */
    int rests;           /* a resting actuator's update leaves it as it is */
    int level;           /* the neutral point has no slope with depth */
    int moving;          /* the forecast carries moving water (HoldPlanner's _moving) */
    drifter_real centre; /* the settings' origin [unit]: the neutral point as the push moves it now */
    /* In moving water: the water's velocity [m/s] and quadrature [m/s] at the first sample's
     * tau_0 = h / 2; the cosine and sine of omega h, the turn from one sample's to the next; the
     * push per unit of quadrature, -heave / omega [unit s/m]. */
    drifter_real w0, q0, turn_c, turn_s, push_gain;
    /* "ou" water: its velocity [m/s] at tau_0 (w0), damped by exp(-h / correlation) from one
     * sample's to the next's, its rate -w / correlation, no turn and no push. */
    drifter_real damp;
    /* Random water: the spread [m] of the forecast's depth at samples 0 .. spread_n - 1 ahead
     * (random_spread; from sample spread_n on it exceeds the band: never inside); NULL: none.
     * min_hold: the fewest samples a hold's first plan holds. */
    const drifter_real *spread;
    int spread_n, min_hold;
} planner_sample;

/* The water now (HoldPlanner's _moving and _centre, EKF._water and EKF._push at tau = 0):
 * whether it moves and the settings' origin; in moving water the forecast's first sample. */
static void sample_water(const drifter_forecast *s, planner_sample *c) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT);
    drifter_real angle = s->omega * DR(0.0), cs = DR_COS(angle), sn = DR_SIN(angle);
    drifter_real w = s->water_w * cs + s->water_q * sn;
    drifter_real quadrature = s->water_q * cs - s->water_w * sn;
    const drifter_real push = -s->heave * quadrature / s->omega;
    c->moving = w != DR(0.0) || s->omega * quadrature != DR(0.0) || push != DR(0.0);  /* NaN: bool(nan) */
    c->centre = s->neutral + push;
    c->w0 = c->q0 = c->push_gain = DR(0.0);
    c->turn_c = DR(1.0);
    c->turn_s = DR(0.0);
    c->damp = DR(1.0);
    c->spread = NULL;
    c->spread_n = 0;
    if (c->moving && DR_ISFINITE(s->correlation)) {  /* EKF._water of "ou": w exp(-tau / correlation) */
        c->w0 = s->water_w * DR_EXP(-(h * DR(0.5)) / s->correlation);
        c->damp = DR_EXP(-h / s->correlation);
    } else if (c->moving) {
        angle = s->omega * (h * DR(0.5));
        cs = DR_COS(angle);
        sn = DR_SIN(angle);
        c->w0 = s->water_w * cs + s->water_q * sn;
        c->q0 = s->water_q * cs - s->water_w * sn;
        c->turn_c = DR_COS(s->omega * h);
        c->turn_s = DR_SIN(s->omega * h);
        c->push_gain = -s->heave / s->omega;
    }
}

/* The limits of the sample's forecasts; `direct`: told from the depth itself (worth its set-up
 * where many plans are forecast). */
static void sample_limits(const drifter_planner *p, drifter_real r, int direct, planner_sample *c) {
    drifter_real limits[3];
    int i;
    limits[0] = p->band;
    limits[1] = DR(DRIFTER_PLANNER_EXCURSION) * p->band;
    limits[2] = drifter_py_max(DR(DRIFTER_PLANNER_RELEASE) * p->band, DR(DRIFTER_PLANNER_RELEASE_MIN));
    c->direct = direct;
    for (i = 0; i < 3; ++i) {
        c->direct = c->direct && depths_within(r, limits[i], &c->low[i], &c->high[i]);
    }
    if (!c->direct) {
        for (i = 0; i < 3; ++i) {
            c->low[i] = 0;
            c->high[i] = limit_bits(limits[i]);
        }
    }
}

static void sample_of(const drifter_planner *p, const drifter_forecast *s, drifter_real r, planner_sample *c) {
    sample_limits(p, r, 0, c);
    c->valve = valve_rate(drifter_py_max(s->depth, DR(0.0)));
    /* With the valve passing oil the update of an actuator at its target moves it by nothing:
     * the gap is 0, so is the run; with none it is 0/0 (see plans_stop). */
    c->rests = c->valve > DR(0.0);
    /* Without a slope the force of a resting actuator is a constant: the slope's term is a
     * zero (or NaN where the depth is, and then the plan is lost already). */
    c->level = s->slope == DR(0.0);
}

/* -- plans -------------------------------------------------------------------------------- */

/* Plan i's first and second targets. */
static drifter_real plan_first(const drifter_planner *p, int i) {
    return p->kick_of[i] < 0 ? p->targets[p->target_of[i]] : p->kicks[(int)p->kick_of[i]];
}

static drifter_real plan_second(const drifter_planner *p, int i) {
    return p->targets[p->target_of[i]];
}

/* A pulse's plans of the first move `kick` [unit] (one of HoldPlanner._candidates' kicks): its
 * returns to the `count` settings of p->targets, safe from where the kick has brought the
 * actuator by the next sample and opposite to it; the kick's slot is *m, the plans' count *n. */
static void pulses(drifter_planner *p, drifter_real kick, drifter_real here, drifter_real valve,
                   drifter_real down, drifter_real up, int count, int *m, int *n) {
    const drifter_real u1 = here + kick;
    drifter_real sign, reach;
    int i;
    if (!(DR(DRIFTER_PLANNER_U_MIN) <= u1 && u1 <= DR(DRIFTER_PLANNER_U_MAX))) {
        return;
    }
    sign = DR_COPYSIGN(DR(1.0), kick);
    reach = here + sign * drifter_py_min(DR_FABS(kick), (sign == DR(-1.0) ? DR(DRIFTER_PLANNER_K_P) : valve)
                                                            * DR(DRIFTER_PLANNER_DT));
    p->kicks[*m] = u1;
    for (i = 0; i < count; ++i) {
        drifter_real move = p->targets[i] - reach;
        /* n < PLANS always (constants() sizes it); the test keeps memory safe regardless. */
        if (is_safe(move, down, up) && np_sign(move) == -sign && *n < DRIFTER_PLANNER_PLANS) {
            p->target_of[*n] = (unsigned char)i;
            p->kick_of[*n] = (signed char)*m;
            ++*n;
        }
    }
    ++*m;
}

/* The pulses' first moves of candidates(): the device's kicks, or one given, or none. */
enum { PLANNER_KICKS, PLANNER_KICK, PLANNER_NO_KICK };

/* The candidates (HoldPlanner._candidates) on the `count` settings `net` [unit] from `centre`
 * (the neutral point as the push moves it): their number; the first *singles are single moves
 * (one start), the others pulses (two), whose first moves are the device's kicks, `kick` alone
 * (PLANNER_KICK) or none. */
static int candidates(drifter_planner *p, const drifter_forecast *s, drifter_real centre,
                      const drifter_real *net, int count, int kicks, drifter_real kick, int *singles) {
    const drifter_real depth = s->depth, here = s->actuator;
    const drifter_real down = safe_move(DR(-1.0), depth), up = safe_move(DR(1.0), depth);
    drifter_real kick_min, across, limit, least, valve;
    int i, k, side, m = 0, n = 0;
    for (i = 0; i < count; ++i) {
        p->targets[i] = np_minimum(np_maximum(centre + net[i], DR(DRIFTER_PLANNER_U_MIN)),
                                   DR(DRIFTER_PLANNER_U_MAX));
    }
    for (i = 0; i < count; ++i) {
        drifter_real move = p->targets[i] - here;
        /* A pulse's second move is the return, opposite to the first. */
        if (is_safe(move, down, up) && (p->pending == DR(0.0) || np_sign(move) == p->pending)) {
            p->target_of[n] = (unsigned char)i;
            p->kick_of[n] = -1;
            ++n;
        }
    }
    *singles = n;
    if (p->pending != DR(0.0) || kicks == PLANNER_NO_KICK) {
        return n;
    }
    valve = valve_rate(drifter_py_max(depth, DR(0.0)));
    if (kicks == PLANNER_KICK) {
        pulses(p, kick, here, valve, down, up, count, &m, &n);
        return n;
    }
    kick_min = drifter_py_max(down, up);
    /* HoldPlanner._kick_ceiling: KICK_SPAN smallest moves, or the kick that carries the drifter
     * across the band within min_hold s where that is more (to KICK_MAX). */
    across = DR(2.0) * p->band
             / (DR(DRIFTER_PLANNER_MIN_HOLD) * DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M) * DR(DRIFTER_PLANNER_DT));
    limit = drifter_py_min(drifter_py_max(DR(DRIFTER_PLANNER_KICK_SPAN) * kick_min,
                                          drifter_py_min(across, DR(DRIFTER_PLANNER_KICK_MAX))),
                           drifter_py_max(DR(DRIFTER_PLANNER_KICK_MAX), DR(2.0) * kick_min));
    /* HoldPlanner._kick_floor: the kick that carries the drifter across the band in the horizon. */
    least = DR(2.0) * p->band
            / (DR(DRIFTER_PLANNER_HORIZON) * DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M) * DR(DRIFTER_PLANNER_DT));
    /* The kicks down (pump) first, then up (valve), each side in increasing size. */
    for (side = 0; side < 2; ++side) {
        for (k = 0; k < DRIFTER_PLANNER_KICKS_N; ++k) {
            const drifter_real size = kick_min * planner_kicks[k];
            if (size <= limit && size >= least) {
                pulses(p, side == 0 ? -size : size, here, valve, down, up, count, &m, &n);
            }
        }
    }
    return n;
}

/* The first step at which an actuator from s->actuator toward `first`, then `second`, rests on
 * `second` within steps 0..last, the valve passing no oil (-1: it does not). */
static int arrival(const drifter_forecast *s, drifter_real first, drifter_real second, drifter_real valve,
                   int last) {
    drifter_real u = s->actuator, mean;
    int j;
    for (j = 0; j <= last; ++j) {
        u = actuator_step(u, j == 0 ? first : second, valve, &mean);
        if (u == second) {
            return j;
        }
    }
    return -1;
}

/* The first step at which the vectorised forecast of these plans stops running the devices
 * (its `moving` flag): DRIFTER_PLANNER_STEPS for never. It only matters where the valve passes
 * no oil: a resting actuator's update is then 0/0 (NaN) while some device still runs, and the
 * flag drops from step a + 1 on only if every plan's actuator first rests on its second target
 * at the same step a >= 1. With a valve that flows the update leaves a resting actuator as it
 * is, and the flag changes nothing. `index` picks the plans (NULL: the first n); n < 0 is the
 * single plan of holding `command`. */
static int plans_stop(const drifter_planner *p, const drifter_forecast *s, const planner_sample *c,
                      const drifter_planner_count *index, int n, drifter_real command) {
    int first_at = -1, i;
    if (c->valve != DR(0.0) || n == 0) {
        return DRIFTER_PLANNER_STEPS;
    }
    for (i = 0; i < (n < 0 ? 1 : n); ++i) {
        int q = index != NULL ? index[i] : i;
        int last = i == 0 ? DRIFTER_PLANNER_STEPS - 1 : first_at;
        int at = n < 0 ? arrival(s, command, command, c->valve, last)
                       : arrival(s, plan_first(p, q), plan_second(p, q), c->valve, last);
        if (i == 0) {
            first_at = at;
        }
        if (at < 1 || at != first_at) {
            return DRIFTER_PLANNER_STEPS;
        }
    }
    return first_at + 1 < DRIFTER_PLANNER_STEPS ? first_at + 1 : DRIFTER_PLANNER_STEPS;
}

/* A forecast between samples: the next sample j, depth [m], velocity [m/s], actuator [unit],
 * samples inside the band and since it was last inside, whether it has entered the band and
 * whether it has ended (lost, or holding enough); in moving water the water's velocity [m/s]
 * and quadrature [m/s] at the next sample. */
typedef struct {
    int j;
    drifter_real d, v, u;
    int inside, outside, entered, ended;
    drifter_real w, q;
} planner_path;

static void path_start(planner_path *f, const drifter_forecast *s, const planner_sample *c) {
    f->j = 0;
    f->d = s->depth;
    f->v = s->velocity;
    f->u = s->actuator;
    f->inside = f->outside = f->entered = f->ended = 0;
    f->w = c->w0;
    f->q = c->q0;
}

/* A forecast's depth [m] one sample on, to the velocity v_new [m/s] (HoldPlanner._errors). */
static inline drifter_real path_move(planner_path *f, drifter_real v_new) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT);
    const drifter_real v = f->v;
    drifter_real d = f->d + half(v + v_new) * h;
    if (bits_of(d) < 0) {  /* d < 0, -0 or a NaN with its sign: the surface as NumPy has it */
        f->v = d < DR(0.0) ? DR(0.0) : v_new;
        d = np_maximum(d, DR(0.0));
    } else {
        f->v = v_new;
    }
    f->d = d;
    return d;
}

/* The hold of HoldPlanner._forecast at a sample whose error's bits are `error` and that is
 * `within` the band or not: 1 where the forecast ends, lost or holding `enough` samples. */
static inline int path_count(planner_path *f, const drifter_planner *p, const planner_sample *c,
                             planner_bits error, int within, int enough) {
    if (within) {
        f->entered = 1;
        f->outside = 0;
    } else {
        ++f->outside;
    }
    if (!(c->low[2 - f->entered] <= error && error <= c->high[2 - f->entered]) || f->outside > p->recover) {
        return 1;
    }
    f->inside += within;
    return f->inside >= enough;
}

/* One sample of a forecast to the velocity v_new [m/s]: 1 where it ends. */
static inline int advance_to(planner_path *f, const drifter_planner *p, const planner_sample *c, drifter_real r,
                             drifter_real v_new, int enough) {
    const drifter_real d = path_move(f, v_new);
    const planner_bits error = c->direct ? bits_of(d) : bits_of(DR_FABS(d - r));
    return path_count(f, p, c, error, c->low[0] <= error && error <= c->high[0], enough);
}

/* advance_to's sample j of a forecast in random water: inside while the error and the spread
 * are (c->spread; from sample spread_n on the spread alone exceeds the band). */
static inline int advance_random(planner_path *f, const drifter_planner *p, const planner_sample *c,
                                 drifter_real r, drifter_real v_new, int enough, int j) {
    const drifter_real d = path_move(f, v_new);
    const planner_bits error = c->direct ? bits_of(d) : bits_of(DR_FABS(d - r));
    return path_count(f, p, c, error, j < c->spread_n && DR_FABS(d - r) + c->spread[j] <= p->band, enough);
}

/* One sample of a forecast in still water under `force` [m/s^2], the actuator's. */
static inline int advance(planner_path *f, const drifter_planner *p, const planner_sample *c, drifter_real r,
                          drifter_real force, int enough) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT);
    const drifter_real drag = DR(DRIFTER_PLANNER_K) / DR(DRIFTER_PLANNER_M);
    const drifter_real v = f->v;
    return advance_to(f, p, c, r, v + (force - drag * v * DR_FABS(v)) * h, enough);
}

/* A forecast's velocity [m/s] one sample on in moving water (HoldPlanner._errors): `base` [unit]
 * the mean actuator less the neutral point, (*w, *q) the water's velocity and quadrature [m/s]
 * at this sample, turned to the next's. The drag is of the velocity relative to the water's.
 * The velocity, its rate omega q and the push -heave q / omega are EKF._water's and EKF._push's;
 * the turn by omega h is the angle-addition recurrence of their cosine and sine (w - i q is
 * (W - i Q) exp(i omega tau)), and the push's quotient is a product by -heave / omega. The
 * random ("ou") water's velocity decays instead, its rate -w / correlation, with no push. */
static inline drifter_real moving_velocity(const planner_path *f, const planner_sample *c,
                                           const drifter_forecast *s, drifter_real base, drifter_real *w,
                                           drifter_real *q, const int random) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT);
    const drifter_real g = DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M);
    const drifter_real drag = DR(DRIFTER_PLANNER_K) / DR(DRIFTER_PLANNER_M);
    const drifter_real water = *w, quadrature = *q, rel = f->v - water;
    drifter_real net = base - c->push_gain * quadrature, dw;
    if (!c->level) {
        net = net - s->slope * (f->d - s->depth);
    }
    if (random) {
        *w = c->damp * water;
        dw = -water / s->correlation;
    } else {
        *w = c->turn_c * water + c->turn_s * quadrature;
        *q = c->turn_c * quadrature - c->turn_s * water;
        dw = s->omega * quadrature;
    }
    return f->v + (g * net - drag * rel * DR_FABS(rel) + dw) * h;
}

/* One sample j of a forecast in moving water: 1 where it ends (random: in random water). */
static inline int moving_sample(planner_path *f, const drifter_planner *p, const planner_sample *c,
                                const drifter_forecast *s, drifter_real r, drifter_real base, drifter_real *w,
                                drifter_real *q, int enough, int j, const int random) {
    const drifter_real v_new = moving_velocity(f, c, s, base, w, q, random);
    return random ? advance_random(f, p, c, r, v_new, enough, j) : advance_to(f, p, c, r, v_new, enough);
}

/* A plan's forecast in moving water (forecast_on): the actuator's force and the water's
 * velocity, rate and push at every sample; `random` (a constant of each caller): in random
 * water, inside while the error and the spread are. */
static inline void moving_forecast(planner_path *f, const drifter_planner *p, const planner_sample *c,
                                   const drifter_forecast *s, drifter_real r, drifter_real first,
                                   drifter_real second, drifter_real neutral0, int enough, int stop, int to,
                                   const int random) {
    drifter_real u = f->u, mean = u, w = f->w, q = f->q;
    int j = f->j;
    for (; j < to; ++j) {
        /* The devices run until the actuator rests on its second target. */
        if (j >= stop || (c->rests && j > 0 && u == second)) {
            break;
        }
        u = actuator_step(u, j == 0 ? first : second, c->valve, &mean);
        if (moving_sample(f, p, c, s, r, mean - neutral0, &w, &q, enough, j, random)) {
            f->ended = 1;
            break;
        }
    }
    if (!f->ended && j < to) {
        /* At rest the mean actuator is the actuator. */
        const drifter_real base = u - neutral0;
        for (; j < to; ++j) {
            if (moving_sample(f, p, c, s, r, base, &w, &q, enough, j, random)) {
                f->ended = 1;
                break;
            }
        }
    }
    f->j = j;
    f->u = u;
    f->w = w;
    f->q = q;
}

/* moving_forecast in the waves' water, and in random water: one function each, so that neither
 * tests the other's water at every sample. */
static void forecast_waves(planner_path *f, const drifter_planner *p, const planner_sample *c,
                           const drifter_forecast *s, drifter_real r, drifter_real first, drifter_real second,
                           drifter_real neutral0, int enough, int stop, int to) {
    moving_forecast(f, p, c, s, r, first, second, neutral0, enough, stop, to, 0);
}

static void forecast_random(planner_path *f, const drifter_planner *p, const planner_sample *c,
                            const drifter_forecast *s, drifter_real r, drifter_real first, drifter_real second,
                            drifter_real neutral0, int enough, int stop, int to) {
    moving_forecast(f, p, c, s, r, first, second, neutral0, enough, stop, to, 1);
}

/* A plan's forecast (HoldPlanner._forecast over _errors) on to sample `to`: `first` over the
 * first sample, `second` after it, the neutral point at `neutral0`, cut short once it holds
 * `enough` samples; the devices run until step `stop` (plans_stop). */
static void forecast_on(planner_path *f, const drifter_planner *p, const planner_sample *c,
                        const drifter_forecast *s, drifter_real r, drifter_real first, drifter_real second,
                        drifter_real neutral0, int enough, int stop, int to) {
    const drifter_real g = DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M);
    drifter_real u = f->u, mean = u, force;
    int j = f->j;
    if (f->ended) {
        return;
    }
    if (c->spread != NULL) {  /* random water, moving or still: its spread */
        forecast_random(f, p, c, s, r, first, second, neutral0, enough, stop, to);
        return;
    }
    if (c->moving) {
        forecast_waves(f, p, c, s, r, first, second, neutral0, enough, stop, to);
        return;
    }
    /* Still water: the water's velocity, its rate and its push are zero. */
    for (; j < to; ++j) {
        /* The devices run until the actuator rests on its second target. */
        if (j >= stop || (c->rests && j > 0 && u == second)) {
            break;
        }
        u = actuator_step(u, j == 0 ? first : second, c->valve, &mean);
        force = c->level ? g * (mean - neutral0) : g * (mean - neutral0 - s->slope * (f->d - s->depth));
        if (advance(f, p, c, r, force, enough)) {
            f->ended = 1;
            break;
        }
    }
    if (!f->ended && j < to) {
        force = g * (u - neutral0);
        for (; j < to; ++j) {
            if (!c->level) {
                force = g * (u - neutral0 - s->slope * (f->d - s->depth));
            }
            if (advance(f, p, c, r, force, enough)) {
                f->ended = 1;
                break;
            }
        }
    }
    f->j = j;
    f->u = u;
}

/* One plan's hold in samples: its forecast from the estimator's state to the horizon, the
 * neutral point moved by `shift`. */
static int forecast(const drifter_planner *p, const planner_sample *c, const drifter_forecast *s, drifter_real r,
                    drifter_real first, drifter_real second, drifter_real shift, int enough, int stop) {
    planner_path f;
    path_start(&f, s, c);
    forecast_on(&f, p, c, s, r, first, second, s->neutral + shift, enough, stop, DRIFTER_PLANNER_STEPS);
    return f.inside;
}

/* Whether plan a sorts strictly before plan b: a longer nominal hold per start (the order of
 * NumPy's stable argsort of -nominal / starts; halving is exact, so is the comparison). */
static int sorts_before(const drifter_planner *p, int a, int b, int singles) {
    const int one_a = a < singles, one_b = b < singles;
    if (one_a == one_b && p->strict) {
        return p->nominal[a] > p->nominal[b];
    }
#if DRIFTER_PLANNER_UNIT_DT
    /* Holds of n samples are n [s], halved exactly: compare twice the holds per start, in
     * integers (the same order, without the soft-float division). */
    return (one_a ? 2 * p->nominal[a] : p->nominal[a]) > (one_b ? 2 * p->nominal[b] : p->nominal[b]);
#else
    {
        const drifter_real per_a = one_a ? HELD(p, p->nominal[a]) : HELD(p, p->nominal[a]) / DR(2.0);
        const drifter_real per_b = one_b ? HELD(p, p->nominal[b]) : HELD(p, p->nominal[b]) / DR(2.0);
        return bits_of(per_a) > bits_of(per_b);
    }
#endif
}

/* A plan's score (HoldPlanner._plan): its worst-case and nominal holds [s] per start, less the
 * tie-break of the smaller move. */
static drifter_real plan_score(drifter_real worst, drifter_real nominal, drifter_real starts, drifter_real tie) {
    return (worst + DR(DRIFTER_PLANNER_NOMINAL) * nominal) / starts - tie;
}

/* The best plan of a search (HoldPlanner._best): its targets [unit], its starts, its score, and
 * its worst-case and nominal holds [samples]. */
typedef struct {
    drifter_real first, second, starts, score;
    int worst, nominal;
} planner_best;

/* HoldPlanner._best: the best of the n plans (the first `singles` single moves), every one
 * forecast at the nominal neutral point, the `top` best of them by the nominal hold per start at
 * `std` [unit] either side too; the plans' score is their worst hold per start. */
static planner_best best_of(drifter_planner *p, const planner_sample *c, const drifter_forecast *s,
                            drifter_real r, int n, int singles, int top, drifter_real std) {
    int i, count = 0, k, best_k = -1, best_worst = 0, stop;
    drifter_real best_score = DR(0.0), starts;
    planner_best best;
    planner_path kick;
    stop = plans_stop(p, s, c, NULL, n, DR(0.0));
    for (i = 0; i < n; ++i) {
        planner_path f;
        if (i < singles) {
            p->nominal[i] = forecast(p, c, s, r, plan_first(p, i), plan_second(p, i), DR(0.0), PLANNER_NEVER,
                                     stop);
            continue;
        }
        /* A kick's pulses share their first sample (the kick): it is forecast once. */
        if (i == singles || p->kick_of[i] != p->kick_of[i - 1]) {
            path_start(&kick, s, c);
            forecast_on(&kick, p, c, s, r, plan_first(p, i), DR(0.0), s->neutral + DR(0.0), PLANNER_NEVER, stop, 1);
        }
        f = kick;
        forecast_on(&f, p, c, s, r, plan_first(p, i), plan_second(p, i), s->neutral + DR(0.0), PLANNER_NEVER, stop,
                    DRIFTER_PLANNER_STEPS);
        p->nominal[i] = f.inside;
    }
    /* The best `top` plans by the nominal hold per start, in sorted order. */
    for (i = 0; i < n; ++i) {
        int pos;
        if (count < top) {
            pos = count++;
        } else if (sorts_before(p, i, p->top[top - 1], singles)) {
            pos = top - 1;
        } else {
            continue;
        }
        while (pos > 0 && sorts_before(p, i, p->top[pos - 1], singles)) {
            p->top[pos] = p->top[pos - 1];
            --pos;
        }
        p->top[pos] = i;
    }
    /* The worst case of the neutral point's uncertainty, for the best plans by the nominal. The
     * first plan of the highest score wins (np.argmax): a plan whose score, with its worst case
     * as long as its nominal, is no higher than the best so far is not forecast further. */
    stop = plans_stop(p, s, c, p->top, count, DR(0.0));
    for (k = 0; k < count; ++k) {
        const int b = p->top[k];
        const drifter_real first = plan_first(p, b), second = plan_second(p, b);
        const drifter_real nominal = HELD(p, p->nominal[b]);
        const drifter_real tie = DR(DRIFTER_PLANNER_TIE) * DR_FABS(first - s->actuator);
        drifter_real score;
        int worst = p->nominal[b], side;
        starts = b < singles ? DR(1.0) : DR(2.0);
        for (side = 0; side < 2; ++side) {
            int shifted;
            /* np.argmax keeps a NaN score (a NaN move) first found and nothing after a NaN. */
            score = plan_score(HELD(p, worst), nominal, starts, tie);
            if (best_k >= 0 && !DR_ISNAN(score) && !(score > best_score)) {
                break;
            }
            /* A hold as long as the least so far changes nothing: it is cut short there. */
            shifted = forecast(p, c, s, r, first, second, side == 0 ? -std : std, worst, stop);
            worst = shifted < worst ? shifted : worst;
        }
        if (side < 2) {
            continue;
        }
        /* The nominal forecast decides between plans the uncertain ones cannot tell apart, then
         * the smaller move. */
        score = plan_score(HELD(p, worst), nominal, starts, tie);
        if (best_k < 0 || (!DR_ISNAN(best_score) && (DR_ISNAN(score) || score > best_score))) {
            best_k = k;
            best_score = score;
            best_worst = worst;
        }
    }
    i = p->top[best_k];
    best.first = plan_first(p, i);
    best.second = plan_second(p, i);
    best.starts = i < singles ? DR(1.0) : DR(2.0);
    best.score = best_score;
    best.worst = best_worst;
    best.nominal = p->nominal[i];
    return best;
}

/* HoldPlanner._net: the index of the grid's setting (from `centre`) nearest `target` [unit], the
 * first of the least distance (np.argmin: the first NaN). */
static int nearest(drifter_real centre, drifter_real target) {
    drifter_real least = DR_FABS(centre + planner_net[0] - target);
    int i, k = 0;
    if (DR_ISNAN(least)) {
        return 0;
    }
    for (i = 1; i < DRIFTER_PLANNER_NET_N; ++i) {
        const drifter_real distance = DR_FABS(centre + planner_net[i] - target);
        if (DR_ISNAN(distance)) {
            return i;
        }
        if (distance < least) {
            least = distance;
            k = i;
        }
    }
    return k;
}

/* HoldPlanner._refine: the plans searched again on the finer grid of DRIFTER_PLANNER_FINE settings
 * (np.linspace) between the neighbours of the best's setting (a pulse's return), with its kick;
 * *best becomes the best of them where that scores higher. */
static void refine(drifter_planner *p, const planner_sample *c, const drifter_forecast *s, drifter_real r,
                   drifter_real std, planner_best *best) {
    const int net = nearest(c->centre, best->second);
    const drifter_real low = planner_net[net > 0 ? net - 1 : 0];
    const int last = DRIFTER_PLANNER_NET_N - 1;
    const drifter_real high = planner_net[net < last ? net + 1 : last];
    const drifter_real delta = high - low, step = delta / (drifter_real)(DRIFTER_PLANNER_FINE - 1);
    const drifter_real kick = best->first - s->actuator;
    drifter_real fine[DRIFTER_PLANNER_FINE];
    int i, n, singles;
    for (i = 0; i < DRIFTER_PLANNER_FINE - 1; ++i) {
        /* NumPy's i * step + low, or (a step of 0) i / (num - 1) * delta + low. */
        fine[i] = step != DR(0.0) ? (drifter_real)i * step + low
                                  : (drifter_real)i / (drifter_real)(DRIFTER_PLANNER_FINE - 1) * delta + low;
    }
    fine[DRIFTER_PLANNER_FINE - 1] = high;
    n = candidates(p, s, c->centre, fine, DRIFTER_PLANNER_FINE,
                   best->starts > DR(1.0) ? PLANNER_KICK : PLANNER_NO_KICK, kick, &singles);
    if (n > 0) {
        const planner_best other = best_of(p, c, s, r, n, singles, 2 * DRIFTER_PLANNER_FINE, std);
        if (other.score > best->score) {
            *best = other;
        }
    }
}

/* HoldPlanner._plan: 1 and the best target in *target, *pulse whether it is a pulse's first
 * move; 0 to leave the actuator (whose hold is `staying` [s]) as it is. */
static int plan(drifter_planner *p, planner_sample *c, const drifter_forecast *s, drifter_real r, int fresh,
                drifter_real staying, drifter_real *target, int *pulse) {
    /* The worst case's spread: a pulse's return ends on its target (the neutral point's alone). */
    const drifter_real std = p->pending != DR(0.0) && DR_ISFINITE(s->return_std) ? s->return_std
                                                                                 : s->neutral_std;
    planner_best best;
    int n, singles;
    n = candidates(p, s, c->centre, planner_net, DRIFTER_PLANNER_NET_N, PLANNER_KICKS, DR(0.0), &singles);
    if (n == 0) {
        return 0;
    }
    sample_limits(p, r, 1, c);
    best = best_of(p, c, s, r, n, singles, DRIFTER_PLANNER_TOP, std);
    if (c->moving) {
        refine(p, c, s, r, std, &best);
    }
    if (fresh && best.nominal < c->min_hold) {
        return 0;
    }
    if (p->pending == DR(0.0) && HELD(p, best.worst) / best.starts <= staying + DR(DRIFTER_PLANNER_GAIN)) {
        return 0;
    }
    *target = drifter_py_min(drifter_py_max(best.first, DR(DRIFTER_PLANNER_U_MIN)), DR(DRIFTER_PLANNER_U_MAX));
    *pulse = best.starts > DR(1.0);
    return 1;
}

/* -- the band ------------------------------------------------------------------------------- */

/* HoldPlanner._record: count a start at t toward the budget (not those of the hold's first
 * DRIFTER_PLANNER_SETTLE s), the ring keeping the last DRIFTER_PLANNER_COUNT. */
static void record(drifter_planner *p, drifter_real t) {
#if DRIFTER_PLANNER_BUDGET
    if (t < p->since + DR(DRIFTER_PLANNER_SETTLE)) {
        return;
    }
    p->ring[(p->ring_head + p->ring_count) % DRIFTER_PLANNER_RING] = t;
    ++p->ring_count;
    if (p->ring_count > DRIFTER_PLANNER_COUNT) {
        p->ring_head = (p->ring_head + 1) % DRIFTER_PLANNER_RING;
        --p->ring_count;
    }
#else
    (void)p;
    (void)t;
#endif
}

/* HoldPlanner._clamped: band [m] within BAND_MIN and BAND_MAX, or base where the water's own
 * band is wider. */
static drifter_real clamped(drifter_real band, drifter_real base) {
    return drifter_py_min(drifter_py_max(band, DR(DRIFTER_PLANNER_BAND_MIN)),
                          drifter_py_max(DR(DRIFTER_PLANNER_BAND_MAX), base));
}

/* HoldPlanner._set_band: the band of a water whose own band is base [m], times a budget's factor. */
static void set_band(drifter_planner *p, drifter_real base) {
    p->band = clamped(base * p->scale, base);
}

/* HoldPlanner._adapt: the band at the hold's sample t of a water whose own band is base [m], a
 * budget's factor on it adapted first (HoldPlanner._adapted: the rate of the ring's starts within
 * the window and the time since the last of them). */
static void adapt(drifter_planner *p, drifter_real t, drifter_real base) {
#if DRIFTER_PLANNER_BUDGET
    drifter_real rate, pace, factor;
    while (p->ring_count > 0 && p->ring[p->ring_head] < t - DR(DRIFTER_PLANNER_WINDOW)) {
        p->ring_head = (p->ring_head + 1) % DRIFTER_PLANNER_RING;
        --p->ring_count;
    }
    if (p->ring_count < DRIFTER_PLANNER_MEASURED) {
        set_band(p, base);
        return;
    }
    rate = DR(3600.0) * ((drifter_real)p->ring_count - DR(0.5))
           / drifter_py_max(t - p->ring[p->ring_head], DR(DRIFTER_PLANNER_DT));
    pace = DR(DRIFTER_PLANNER_DT) * DR(DRIFTER_PLANNER_STARTS_PER_HOUR) / DR(3600.0);
    factor = DR_POW(rate / DR(DRIFTER_PLANNER_STARTS_PER_HOUR),
                    DR(DRIFTER_PLANNER_ADAPT_GAIN) / (drifter_real)p->ring_count * pace);
    /* The factor of the clamped band: no windup beyond the band's range. */
    p->scale = clamped(base * (p->scale * factor), base) / base;
#else
    (void)t;
#endif
    set_band(p, base);
}

/* random_spread at samples j = 0, 1, ... ahead (tau = dt (j + 1)) into spread, until it exceeds
 * the band (c->spread_n samples), as HoldPlanner.step's; and HoldPlanner._min_hold: at most a
 * quarter of the time the spread alone takes to fill the band. */
static void random_spreads(const drifter_planner *p, const drifter_forecast *s, drifter_real *spread,
                           planner_sample *c) {
    const drifter_real corr = s->correlation, scale = DR(2.0) * (corr * corr);
    drifter_real filled = DR_INF;
    int j;
    for (j = 0; j < DRIFTER_PLANNER_STEPS; ++j) {
        const drifter_real x = DR(DRIFTER_PLANNER_DT) * (drifter_real)(j + 1) / corr;
        const drifter_real decayed = -DR_EXPM1(-x);
        const drifter_real variance = scale * (x - decayed - DR(0.5) * (decayed * decayed));
        spread[j] = s->random_std * DR_SQRT(drifter_py_max(variance, DR(0.0)));
        if (spread[j] >= p->band && !DR_ISFINITE(filled)) {
            filled = DR(DRIFTER_PLANNER_DT) * (drifter_real)(j + 1);
        }
        if (spread[j] > p->band) {
            break;
        }
    }
    c->spread = spread;
    c->spread_n = j;
    c->min_hold = samples_for(p, drifter_py_min(DR(DRIFTER_PLANNER_MIN_HOLD), DR(0.25) * filled));
}

/* -- the API -------------------------------------------------------------------------------- */

void drifter_planner_init(drifter_planner *p) {
    int n;
#if DRIFTER_PLANNER_DEFAULT_BAND
    p->band = default_band();
#else
    p->band = DR(DRIFTER_PLANNER_BAND);
#endif
    p->still_band = p->band;
    p->scale = DR(1.0);
    p->engaged = 0;
    p->has_r = 0;
    p->r = DR_NAN;
    p->ring_head = p->ring_count = 0;
    p->since = DR_NAN;
    p->pending = DR(0.0);
    p->fresh = 0;
    /* The Python's holds are sums of the sample time, one a sample held. */
    p->strict = 1;
#if !DRIFTER_PLANNER_UNIT_DT
    p->held[0] = DR(0.0);
    for (n = 1; n <= DRIFTER_PLANNER_STEPS; ++n) {
        p->held[n] = p->held[n - 1] + DR(DRIFTER_PLANNER_DT);
        p->strict = p->strict && p->held[n] > p->held[n - 1];
    }
#endif
    /* The most samples outside the band a forecast holds: its time outside is at most recover. */
    for (n = DRIFTER_PLANNER_STEPS; n >= 0 && !(HELD(p, n) <= DR(DRIFTER_PLANNER_RECOVER)); --n) {
    }
    p->recover = n;
    p->min_hold = samples_for(p, DR(DRIFTER_PLANNER_MIN_HOLD));
    p->replan = samples_for(p, DR(DRIFTER_PLANNER_REPLAN));
}

int drifter_planner_engage(drifter_planner *p, drifter_real t, drifter_real error, drifter_real velocity,
                           drifter_real neutral_std, drifter_real r, drifter_real random_std) {
    /* Random water carries the drifter at about its std, and tells its velocity from the
     * neutral offset only over minutes. */
    const drifter_real capture_speed = DR(DRIFTER_PLANNER_CAPTURE_SPEED) + random_std;
    const drifter_real release_speed = DR(DRIFTER_PLANNER_RELEASE_SPEED) + DR(2.0) * random_std;
    drifter_real capture_std = DR(DRIFTER_PLANNER_CAPTURE_STD);
    if (random_std > DR(0.0)) {
        capture_std *= DR(DRIFTER_PLANNER_RANDOM_STD_FACTOR);
        set_band(p, DR(DRIFTER_PLANNER_RANDOM_BAND));
    }
    if (!p->has_r || r != p->r) {
        p->has_r = 1;
        p->r = r;
        p->engaged = 0;
        p->since = DR_NAN;
        p->ring_head = p->ring_count = 0;
    }
    if (p->engaged
        && (DR_FABS(error) > drifter_py_max(DR(DRIFTER_PLANNER_RELEASE) * p->band, DR(DRIFTER_PLANNER_RELEASE_MIN))
            || DR_FABS(velocity) > release_speed)) {
        p->engaged = 0;
    } else if (!p->engaged && DR_FABS(error) <= DR(DRIFTER_PLANNER_CAPTURE) * p->band
               && DR_FABS(velocity) <= capture_speed
               && neutral_std <= capture_std) {
        p->engaged = 1;
        p->pending = DR(0.0);
        p->fresh = 1;
        if (DR_ISNAN(p->since)) {
            p->since = t;
        }
    }
    return p->engaged;
}

int drifter_planner_step(drifter_planner *p, drifter_real t, drifter_real r, const drifter_forecast *state,
                         drifter_real command, drifter_real *target) {
    const int fresh = p->fresh, random = state->random_std > DR(0.0);
    int need;
    planner_sample c;
    drifter_real staying = DR(0.0), best = DR(0.0), base;
    drifter_real spread[DRIFTER_PLANNER_STEPS];  /* random water's (on the stack: no static RAM) */
    int pulse = 0;
    sample_water(state, &c);
    /* The band of the water, times a budget's factor. */
    base = random ? DR(DRIFTER_PLANNER_RANDOM_BAND) : c.moving ? DR(DRIFTER_PLANNER_MOVING_BAND) : p->still_band;
    adapt(p, t, base);
    p->fresh = 0;
    sample_of(p, state, r, &c);
    c.min_hold = p->min_hold;
    if (random) {
        random_spreads(p, state, spread, &c);
    }
    need = fresh ? c.min_hold : p->replan;
    if (p->pending == DR(0.0)) {
        /* Cut short once it holds `need`; short of that, it is the whole hold. */
        const int held = forecast(p, &c, state, r, command, command, DR(0.0), need,
                                  plans_stop(p, state, &c, NULL, -1, command));
        if (held >= need) {
            return 0;
        }
        staying = HELD(p, held);
    }
    if (!plan(p, &c, state, r, fresh, staying, &best, &pulse)) {
        if (fresh || p->pending != DR(0.0)) {  /* no hold to begin, or no safe return of a pulse */
            p->engaged = 0;
            p->pending = DR(0.0);
        }
        return 0;
    }
    p->pending = pulse ? -DR_COPYSIGN(DR(1.0), best - state->actuator) : DR(0.0);
    record(p, t);
    *target = best;
    return 1;
}
