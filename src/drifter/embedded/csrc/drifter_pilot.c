/* drifter: the on-board pilot, from readings to an actuator target (drifter.pilot.Pilot.step).
 *
 * The estimator fuses the readings with the target held over the last interval; once a dive
 * has arrived the hold planner holds the depth with few starts; otherwise the controller acts
 * on the state measured from the estimated neutral point, and the pilot returns the absolute
 * target within the end stops. Every parameter is a constant of drifter_config.h. */
#include "drifter_pilot.h"
#include "drifter_physics.h"

static drifter_real clip(drifter_real x, drifter_real lo, drifter_real hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* The pilot's drifter (drifter_safe_move's constants). */
static const drifter_devices pilot_devices = {DR(DRIFTER_K_P), DR(DRIFTER_PUMP_MIN_ON), DR(DRIFTER_K_PQ),
                                              DR(DRIFTER_K_DP), DR(DRIFTER_DP0), DR(DRIFTER_VALVE_MIN_ON)};

/* The smallest move issued: a safe one, and near the setpoint the deadband. */
static drifter_real smallest_move(const drifter_pilot *p, drifter_real move, drifter_real r) {
    drifter_real depth = p->x_hat[0];
    int near = DR_FABS(depth - r) <= DR(DRIFTER_PILOT_DEADBAND_RANGE);
    drifter_real least =
        drifter_safe_move(&pilot_devices, move, depth, DR(DRIFTER_PILOT_PULSE_FACTOR), DR(0.0));
    return DR_FMAX(least, near ? DR(DRIFTER_PILOT_DEADBAND) : DR(0.0));
}

void drifter_pilot_init(drifter_pilot *p) {
    drifter_controller_init(&p->controller);
    drifter_bank_init(&p->estimator);
#if DRIFTER_PILOT_HOLD
    drifter_planner_init(&p->planner);
#endif
    p->holding = 0;
    p->has_command = 0;
    p->command = DR(0.0);
    p->at = DR_NAN;
    p->x_hat[0] = p->x_hat[1] = p->x_hat[2] = DR_NAN;
    p->neutral = DR_NAN;
    p->frame = DR_NAN;
#if DRIFTER_PILOT_WATER_FRAME
    p->r_ref = p->r_last = DR_NAN;
#endif
}

#if DRIFTER_PILOT_HOLD
/* Whether the planner holds at this sample (net_std: the estimator's); a hold that ends
 * restarts the controller. */
static int pilot_hold(drifter_pilot *p, drifter_real t, drifter_real r, drifter_real net_std) {
    drifter_real water[6];  /* the leader's: its random water's std (engage's) */
    int holding;
    if (!p->has_command) {
        return 0;
    }
    drifter_ekf_water(drifter_bank_lead(&p->estimator), water);
    holding = drifter_planner_engage(&p->planner, t, p->x_hat[0] - r, p->x_hat[1], net_std, r, water[5]);
    if (p->holding && !holding) {
        p->holding = 0;
        drifter_controller_restart(&p->controller);
    }
    p->holding = holding;
    return holding;
}

/* The estimator's state (its estimate and net std) as the planner forecasts from it. */
static void pilot_forecast(const drifter_pilot *p, const drifter_real estimate[4], drifter_real net_std,
                           drifter_forecast *f) {
    const drifter_ekf *e = drifter_bank_lead(&p->estimator);
    drifter_real d = DR_FMAX(estimate[0], DR(0.0));
    drifter_real low = DR_FMAX(d - DR(0.5), DR(0.0));
    drifter_real high = d + DR(0.5);
    drifter_real water[6];
    f->depth = d;
    f->velocity = estimate[1];
    f->actuator = estimate[2];
    f->neutral = drifter_ekf_neutral_point(e, d);
    f->slope = (drifter_ekf_neutral_point(e, high) - drifter_ekf_neutral_point(e, low)) / (high - low);
    f->neutral_std = net_std;
    f->return_std = drifter_ekf_neutral_std(e);
    /* The leader's water (still water: none). */
    drifter_ekf_water(e, water);
    f->water_w = water[0];
    f->water_q = water[1];
    f->omega = water[2];
    f->heave = water[3];
    f->correlation = water[4];
    f->random_std = water[5];
}
#endif

drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m) {
    drifter_real r = setpoint_m;
    const drifter_ekf *lead;
    drifter_real estimate[4];
    drifter_real held, u_rel, u_c;
#if DRIFTER_PILOT_HOLD
    drifter_real net_std;
#endif
#if DRIFTER_PILOT_WATER_FRAME
    /* Pilot._water_shift: a setpoint that moves with the water is held in its frame. */
    if (!(DR_FABS(setpoint_m - p->r_last) <= DR(DRIFTER_PILOT_SETPOINT_JUMP))) {
        p->r_ref = setpoint_m;  /* a jump, or the first setpoint */
    }
    p->r_last = setpoint_m;
    depth_m = depth_m - (setpoint_m - p->r_ref);
    r = p->r_ref;
#endif
    if (p->has_command) {
        held = p->command;
    } else {  /* before any command the actuator held its own reading (0 if missing) */
        held = DR_ISFINITE(actuator_unit) ? actuator_unit : DR(0.0);
    }
    drifter_bank_update(&p->estimator, t, depth_m, actuator_unit, held);
    lead = drifter_bank_lead(&p->estimator);
    drifter_ekf_estimate(lead, estimate);
    drifter_ekf_x_hat(estimate, p->x_hat);
    p->neutral = estimate[3];
#if DRIFTER_PILOT_HOLD
    net_std = drifter_ekf_net_std(lead);  /* once a sample: engage and forecast share it */
    if (pilot_hold(p, t, r, net_std)) {
        drifter_forecast forecast;
        drifter_real target;
        pilot_forecast(p, estimate, net_std, &forecast);
        if (drifter_planner_step(&p->planner, t, r, &forecast, p->command, &target)) {
            p->command = target;
            p->at = p->neutral;
        }
        if (p->planner.engaged) {
            return p->command;
        }
        /* No safe plan holds the band: the controller goes on from its own state. */
        p->holding = 0;
    }
#endif
    /* The controller's state is measured from the estimated neutral point: tell it how far
     * that origin moved since its last step (a revised estimate is no motion of the device). */
    if (DR_ISFINITE(p->frame)) {
        drifter_controller_reframe(&p->controller, p->neutral - p->frame);
    }
    p->frame = p->neutral;
    u_rel = drifter_controller_step(&p->controller, t, p->x_hat, r);
    if (p->has_command && !drifter_controller_changed(&p->controller)) {
        if (DR_FABS(p->neutral - p->at) <= DR(DRIFTER_PILOT_FOLLOW)) {
            return p->command;  /* leave the actuator as it is: no start from estimate noise */
        }
        u_rel = p->command - p->at;  /* the same push from the moved neutral point */
    }
    u_c = clip(u_rel + p->neutral, DR(DRIFTER_U_MIN), DR(DRIFTER_U_MAX));
    if (p->has_command) {
        drifter_real move = u_c - p->command;
        if (DR(0.0) < DR_FABS(move) && DR_FABS(move) < smallest_move(p, move, r)) {
            return p->command;  /* a move the device cannot make, or too small */
        }
    }
    p->command = u_c;
    p->at = p->neutral;
    p->has_command = 1;
    return u_c;
}

const char *drifter_pilot_version(void) {
    return DRIFTER_VERSION_STRING;
}
