/* drifter_bank: the pilot's estimator, a bank of EKFs on the same readings whose best-fitting one
 * leads (drifter.estimators.bank.EKFBank); a single EKF (drifter.estimators.ekf.EKF) is a bank
 * of one.
 *
 * Each filter (drifter_ekf.h) is of its own kind: its water model and prior. With DRIFTER_BANK
 * the filters are weighed by the sum of their depth readings' predictive log densities,
 * forgotten over DRIFTER_BANK_MEMORY s, while the leader's speed is below
 * DRIFTER_BANK_EVIDENCE_SPEED; another filter takes the lead once its weight beats the
 * leader's by DRIFTER_BANK_MARGIN nats. The leader is the one estimate the pilot sees.
 * The caller owns the struct; nothing else holds state. */
#ifndef DRIFTER_BANK_H
#define DRIFTER_BANK_H

#include "drifter_ekf.h"

typedef struct {
    drifter_ekf filters[DRIFTER_EKF_KINDS];   /* of the kinds drifter_ekf_kinds, in order */
    drifter_real weights[DRIFTER_EKF_KINDS];  /* forgotten log-likelihoods [nats] */
    int leader;                               /* the filter that leads */
} drifter_bank;

/* Forget everything (Python reset()): every filter from its prior, the first leading. */
void drifter_bank_init(drifter_bank *b);

/* Fuse the readings at t [s] into every filter (drifter_ekf_update's arguments), weigh them and
 * choose the leader (drifter_bank_lead: its estimate is the bank's). */
void drifter_bank_update(drifter_bank *b, drifter_real t, drifter_real depth, drifter_real actuator,
                         drifter_real held);

/* The filter that leads. */
const drifter_ekf *drifter_bank_lead(const drifter_bank *b);

#endif /* DRIFTER_BANK_H */
