/* drifter: the hold planner (drifter.planner.HoldPlanner) in still water.
 *
 * A port of the Python, formula for formula and in the same order of operations, so that in
 * double precision its holds, its scores and so its choices are the Python's. The Python
 * forecasts every plan at once (NumPy arrays); here each plan is forecast on its own, which
 * gives the same numbers: the plans' forecasts only meet in the loop's two early exits (every
 * plan lost: each plan here stops when it is lost, its hold no longer changing) and in its
 * "a device still runs" flag, whose skipped update leaves a resting actuator as it is unless
 * the valve passes no oil (then see plans_stop).
 *
 * NumPy's semantics are kept where they differ from C's: np.minimum / np.maximum / np.sign /
 * np.argmax propagate NaN, Python's min / max return their first argument unless the second
 * is strictly smaller / larger. The best plans are the first DRIFTER_PLANNER_TOP in the order
 * of a stable sort (equal keys in the order of the plans). */
#include "drifter_planner.h"

#include <stddef.h>

static const drifter_real planner_net[DRIFTER_PLANNER_NET_N] = DRIFTER_PLANNER_NET;
static const drifter_real planner_kicks[DRIFTER_PLANNER_KICKS_N] = DRIFTER_PLANNER_KICKS;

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

static drifter_real py_min(drifter_real a, drifter_real b) {
    return b < a ? b : a;
}

static drifter_real py_max(drifter_real a, drifter_real b) {
    return b > a ? b : a;
}

/* -- the device ----------------------------------------------------------------------------- */

/* Valve flow rate f(d) [unit/s] at depth d (drifter.physics.valve_rate). */
static drifter_real valve_rate(drifter_real depth) {
    drifter_real q = DR(DRIFTER_PLANNER_K_DP) * depth + DR(DRIFTER_PLANNER_DP0);
    return DR(DRIFTER_PLANNER_K_PQ) * DR_SQRT(q > DR(0.0) ? q : DR(0.0));
}

/* drifter.planner.safe_move with the planner's pulse factor and smallest move. */
static drifter_real safe_move(drifter_real move, drifter_real depth) {
    drifter_real pulse;
    if (move < DR(0.0)) {
        pulse = DR(DRIFTER_PLANNER_K_P) * DR(DRIFTER_PLANNER_PUMP_MIN_ON);
    } else {
        pulse = valve_rate(py_max(depth, DR(0.0))) * DR(DRIFTER_PLANNER_VALVE_MIN_ON);
    }
    return py_max(DR(DRIFTER_PLANNER_PULSE_FACTOR) * pulse, DR(DRIFTER_PLANNER_SMALLEST_MOVE));
}

#if DRIFTER_PLANNER_DEFAULT_BAND
/* drifter.planner.default_band: CYCLE times the smallest kick's velocity, within BAND_RANGE. */
static drifter_real default_band(void) {
    drifter_real kick = DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M) * safe_move(DR(-1.0), DR(0.0))
                        * DR(DRIFTER_PLANNER_DT);
    return py_min(py_max(DR(DRIFTER_PLANNER_CYCLE) * kick, DR(DRIFTER_PLANNER_BAND_LOW)),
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
    drifter_real gap = target - u;
    drifter_real rate = gap < DR(0.0) ? DR(DRIFTER_PLANNER_K_P) : valve;
    drifter_real run = np_minimum(DR_FABS(gap) / rate, h);
    drifter_real u_end = u + np_sign(gap) * rate * run;
    *mean = u_end - (u_end - u) * run / (DR(2.0) * h);
    return u_end;
}

/* -- plans -------------------------------------------------------------------------------- */

/* The candidates (HoldPlanner._candidates) into p->first / p->second: their number; the first
 * *singles are single moves (one start), the others pulses (two). */
static int candidates(drifter_planner *p, const drifter_forecast *s, int *singles) {
    const drifter_real depth = s->depth, here = s->actuator;
    const drifter_real down = safe_move(DR(-1.0), depth), up = safe_move(DR(1.0), depth);
    drifter_real targets[DRIFTER_PLANNER_NET_N];
    drifter_real kick_min, limit, valve;
    int i, k, side, n = 0;
    /* Settings around the neutral point (the water's push moves it by nothing in still water). */
    for (i = 0; i < DRIFTER_PLANNER_NET_N; ++i) {
        targets[i] = np_minimum(np_maximum(s->neutral + planner_net[i], DR(DRIFTER_PLANNER_U_MIN)),
                                DR(DRIFTER_PLANNER_U_MAX));
    }
    if (p->pending != DR(0.0)) {
        /* A pulse's second move: the return, opposite to the first. */
        for (i = 0; i < DRIFTER_PLANNER_NET_N; ++i) {
            drifter_real move = targets[i] - here;
            if (is_safe(move, down, up) && np_sign(move) == p->pending) {
                p->first[n] = p->second[n] = targets[i];
                ++n;
            }
        }
        *singles = n;
        return n;
    }
    for (i = 0; i < DRIFTER_PLANNER_NET_N; ++i) {
        if (is_safe(targets[i] - here, down, up)) {
            p->first[n] = p->second[n] = targets[i];
            ++n;
        }
    }
    *singles = n;
    kick_min = py_max(down, up);
    limit = py_max(DR(20.0), DR(2.0) * kick_min);
    valve = valve_rate(py_max(depth, DR(0.0)));
    /* The kicks down (pump) first, then up (valve), each side in increasing size. */
    for (side = 0; side < 2; ++side) {
        for (k = 0; k < DRIFTER_PLANNER_KICKS_N; ++k) {
            drifter_real kick = kick_min * planner_kicks[k];
            drifter_real u1, sign, reach;
            if (!(kick <= limit)) {
                continue;
            }
            kick = side == 0 ? -kick : kick;
            u1 = here + kick;
            if (!(DR(DRIFTER_PLANNER_U_MIN) <= u1 && u1 <= DR(DRIFTER_PLANNER_U_MAX))) {
                continue;
            }
            sign = DR_COPYSIGN(DR(1.0), kick);
            reach = here + sign * py_min(DR_FABS(kick), (sign == DR(-1.0) ? DR(DRIFTER_PLANNER_K_P) : valve)
                                                        * DR(DRIFTER_PLANNER_DT));
            for (i = 0; i < DRIFTER_PLANNER_NET_N; ++i) {
                drifter_real move = targets[i] - reach;
                /* n < PLANS always (constants() sizes it); the test keeps memory safe regardless. */
                if (is_safe(move, down, up) && np_sign(move) == -sign && n < DRIFTER_PLANNER_PLANS) {
                    p->first[n] = u1;
                    p->second[n] = targets[i];
                    ++n;
                }
            }
        }
    }
    return n;
}

/* The first step at which the vectorised forecast of these plans stops running the devices
 * (its `moving` flag): DRIFTER_PLANNER_STEPS for never. It only matters where the valve passes
 * no oil: a resting actuator's update is then 0/0 (NaN) while some device still runs, and the
 * flag drops from step a + 1 on only if every plan's actuator first rests on its second target
 * at the same step a >= 1. With a valve that flows the update leaves a resting actuator as it
 * is, and the flag changes nothing. `index` picks the plans (NULL: the first n). */
static int plans_stop(const drifter_forecast *s, const drifter_real *first, const drifter_real *second,
                      const int *index, int n) {
    const drifter_real valve = valve_rate(py_max(s->depth, DR(0.0)));
    int arrival = -1, i, j;
    if (valve != DR(0.0) || n == 0) {
        return DRIFTER_PLANNER_STEPS;
    }
    for (i = 0; i < n; ++i) {
        int q = index != NULL ? index[i] : i;
        int last = i == 0 ? DRIFTER_PLANNER_STEPS - 1 : arrival;
        drifter_real u = s->actuator, mean;
        int at = -1;
        for (j = 0; j <= last; ++j) {
            u = actuator_step(u, j == 0 ? first[q] : second[q], valve, &mean);
            if (u == second[q]) {
                at = j;
                break;
            }
        }
        if (i == 0) {
            arrival = at;
        }
        if (at < 1 || at != arrival) {
            return DRIFTER_PLANNER_STEPS;
        }
    }
    return arrival + 1 < DRIFTER_PLANNER_STEPS ? arrival + 1 : DRIFTER_PLANNER_STEPS;
}

/* One plan's hold [s] (HoldPlanner._forecast over _errors): `first` over the first sample,
 * `second` after it, the neutral point moved by `shift`, cut short once it holds `enough`;
 * the devices run until step `stop` (plans_stop). */
static drifter_real forecast(const drifter_planner *p, const drifter_forecast *s, drifter_real r,
                             drifter_real first, drifter_real second, drifter_real shift, drifter_real enough,
                             int stop) {
    const drifter_real h = DR(DRIFTER_PLANNER_DT), band = p->band;
    const drifter_real far = py_max(DR(DRIFTER_PLANNER_RELEASE) * band, DR(DRIFTER_PLANNER_RELEASE_MIN));
    const drifter_real g = DR(DRIFTER_PLANNER_K_UF) / DR(DRIFTER_PLANNER_M);
    const drifter_real drag = DR(DRIFTER_PLANNER_K) / DR(DRIFTER_PLANNER_M);
    const drifter_real neutral0 = s->neutral + shift;
    const drifter_real valve = valve_rate(py_max(s->depth, DR(0.0)));
    drifter_real d = s->depth, v = s->velocity, u = s->actuator, mean = u;
    drifter_real inside = DR(0.0), outside = DR(0.0);
    int entered = 0, holding = 1, j;
    for (j = 0; j < DRIFTER_PLANNER_STEPS; ++j) {
        drifter_real net, a, v_new, error;
        int within;
        if (j < stop) {
            u = actuator_step(u, j == 0 ? first : second, valve, &mean);
        } else {
            mean = u;
        }
        /* Still water: the water's velocity, its rate and its push are zero. */
        net = mean - neutral0 - s->slope * (d - s->depth);
        a = g * net - drag * v * DR_FABS(v);
        v_new = v + a * h;
        d = d + DR(0.5) * (v + v_new) * h;
        v = d < DR(0.0) ? DR(0.0) : v_new;
        d = np_maximum(d, DR(0.0));
        error = DR_FABS(d - r);
        within = error <= band;
        entered = entered || within;
        outside = within ? DR(0.0) : outside + h;
        holding = holding && error <= (entered ? DR(DRIFTER_PLANNER_EXCURSION) * band : far)
                  && outside <= DR(DRIFTER_PLANNER_RECOVER);
        if (within && holding) {
            inside += h;
        }
        if (!holding || inside >= enough) {
            break;
        }
    }
    return inside;
}

/* The sort key of plan i, -nominal / starts: the best first. */
static drifter_real plan_key(const drifter_planner *p, int i, int singles) {
    return -p->nominal[i] / (i < singles ? DR(1.0) : DR(2.0));
}

/* Whether key a sorts strictly before key b (NumPy sorts NaN last). */
static int sorts_before(drifter_real a, drifter_real b) {
    return a < b || (DR_ISNAN(b) && !DR_ISNAN(a));
}

/* HoldPlanner._plan: 1 and the best target in *target, *pulse whether it is a pulse's first
 * move; 0 to leave the actuator (whose hold is `staying` [s]) as it is. */
static int plan(drifter_planner *p, const drifter_forecast *s, drifter_real r, int fresh, drifter_real staying,
                drifter_real *target, int *pulse) {
    int singles, n, i, count = 0, k, best_k = 0, stop;
    drifter_real best_score = DR(0.0), best_worst = DR(0.0), starts;
    n = candidates(p, s, &singles);
    if (n == 0) {
        return 0;
    }
    stop = plans_stop(s, p->first, p->second, NULL, n);
    for (i = 0; i < n; ++i) {
        p->nominal[i] = forecast(p, s, r, p->first[i], p->second[i], DR(0.0), DR_INF, stop);
    }
    /* The best DRIFTER_PLANNER_TOP plans by the nominal hold per start, in sorted order. */
    for (i = 0; i < n; ++i) {
        drifter_real key = plan_key(p, i, singles);
        int pos;
        if (count < DRIFTER_PLANNER_TOP) {
            pos = count++;
        } else if (sorts_before(key, plan_key(p, p->top[DRIFTER_PLANNER_TOP - 1], singles))) {
            pos = DRIFTER_PLANNER_TOP - 1;
        } else {
            continue;
        }
        while (pos > 0 && sorts_before(key, plan_key(p, p->top[pos - 1], singles))) {
            p->top[pos] = p->top[pos - 1];
            --pos;
        }
        p->top[pos] = i;
    }
    /* The worst case of the neutral point's uncertainty, for the best plans by the nominal. */
    stop = plans_stop(s, p->first, p->second, p->top, count);
    for (k = 0; k < count; ++k) {
        const int b = p->top[k];
        drifter_real worst = p->nominal[b], score;
        worst = np_minimum(worst, forecast(p, s, r, p->first[b], p->second[b], -s->neutral_std, DR_INF, stop));
        worst = np_minimum(worst, forecast(p, s, r, p->first[b], p->second[b], s->neutral_std, DR_INF, stop));
        starts = b < singles ? DR(1.0) : DR(2.0);
        /* The nominal forecast decides between plans the uncertain ones cannot tell apart, then
         * the smaller move. */
        score = (worst + DR(DRIFTER_PLANNER_NOMINAL) * p->nominal[b]) / starts
                - DR(DRIFTER_PLANNER_TIE) * DR_FABS(p->first[b] - s->actuator);
        if (k == 0 || (!DR_ISNAN(best_score) && (DR_ISNAN(score) || score > best_score))) {
            best_k = k;
            best_score = score;
            best_worst = worst;
        }
    }
    i = p->top[best_k];
    starts = i < singles ? DR(1.0) : DR(2.0);
    if (fresh && p->nominal[i] < DR(DRIFTER_PLANNER_MIN_HOLD)) {
        return 0;
    }
    if (p->pending == DR(0.0) && best_worst / starts <= staying + DR(DRIFTER_PLANNER_GAIN)) {
        return 0;
    }
    *target = py_min(py_max(p->first[i], DR(DRIFTER_PLANNER_U_MIN)), DR(DRIFTER_PLANNER_U_MAX));
    *pulse = starts > DR(1.0);
    return 1;
}

/* -- the band ------------------------------------------------------------------------------- */

/* HoldPlanner._record: count a start at t and adapt the band to the budget. */
static void record(drifter_planner *p, drifter_real t) {
#if DRIFTER_PLANNER_BUDGET
    drifter_real rate, weight, factor;
    if (t < p->since + DR(DRIFTER_PLANNER_SETTLE)) {
        return;
    }
    if (p->ring_count == DRIFTER_PLANNER_RING) {
        /* Only when moves come faster than one a sample: the oldest is forgotten. */
        p->ring_head = (p->ring_head + 1) % DRIFTER_PLANNER_RING;
        --p->ring_count;
    }
    p->ring[(p->ring_head + p->ring_count) % DRIFTER_PLANNER_RING] = t;
    ++p->ring_count;
    while (p->ring_count > 0 && p->ring[p->ring_head] < t - DR(DRIFTER_PLANNER_WINDOW)) {
        p->ring_head = (p->ring_head + 1) % DRIFTER_PLANNER_RING;
        --p->ring_count;
    }
    if (p->ring_count < 5) {
        p->adapted = t;
        return;
    }
    rate = DR(3600.0) * (drifter_real)(p->ring_count - 1) / py_max(t - p->ring[p->ring_head], DR(DRIFTER_PLANNER_DT));
    weight = py_min((t - p->adapted) / DR(DRIFTER_PLANNER_ADAPT_TIME), DR(1.0));
    p->adapted = t;
    factor = DR_POW(rate / DR(DRIFTER_PLANNER_STARTS_PER_HOUR), DR(DRIFTER_PLANNER_ADAPT_GAIN) * weight);
    p->band = py_min(py_max(p->band * factor, DR(DRIFTER_PLANNER_BAND_MIN)), DR(DRIFTER_PLANNER_BAND_MAX));
#else
    (void)p;
    (void)t;
#endif
}

/* -- the API -------------------------------------------------------------------------------- */

void drifter_planner_init(drifter_planner *p) {
#if DRIFTER_PLANNER_DEFAULT_BAND
    p->band = default_band();
#else
    p->band = DR(DRIFTER_PLANNER_BAND);
#endif
    p->engaged = 0;
    p->has_r = 0;
    p->r = DR_NAN;
    p->ring_head = p->ring_count = 0;
    p->since = DR_NAN;
    p->adapted = DR_NAN;
    p->pending = DR(0.0);
    p->fresh = 0;
}

int drifter_planner_engage(drifter_planner *p, drifter_real t, drifter_real error, drifter_real velocity,
                           drifter_real neutral_std, drifter_real r) {
    if (!p->has_r || r != p->r) {
        p->has_r = 1;
        p->r = r;
        p->engaged = 0;
        p->since = DR_NAN;
        p->ring_head = p->ring_count = 0;
    }
    if (p->engaged && DR_FABS(error) > py_max(DR(DRIFTER_PLANNER_RELEASE) * p->band, DR(DRIFTER_PLANNER_RELEASE_MIN))) {
        p->engaged = 0;
    } else if (!p->engaged && DR_FABS(error) <= DR(DRIFTER_PLANNER_CAPTURE) * p->band
               && DR_FABS(velocity) <= DR(DRIFTER_PLANNER_CAPTURE_SPEED)
               && neutral_std <= DR(DRIFTER_PLANNER_CAPTURE_STD)) {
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
    const int fresh = p->fresh;
    const drifter_real need = fresh ? DR(DRIFTER_PLANNER_MIN_HOLD) : DR(DRIFTER_PLANNER_REPLAN);
    drifter_real staying = DR(0.0), best = DR(0.0);
    int pulse = 0;
    p->fresh = 0;
    if (p->pending == DR(0.0)) {
        /* Cut short once it holds `need`; short of that, it is the whole hold. */
        staying = forecast(p, state, r, command, command, DR(0.0), need,
                           plans_stop(state, &command, &command, NULL, 1));
        if (staying >= need) {
            return 0;
        }
    }
    if (!plan(p, state, r, fresh, staying, &best, &pulse)) {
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
