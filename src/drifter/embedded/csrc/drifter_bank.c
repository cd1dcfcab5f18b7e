/* drifter_bank: a bank of EKFs, the best-fitting one leading (drifter.estimators.bank.EKFBank), see
 * drifter_bank.h. EKFBank._advance line by line: the weight of a sample is decided on the leader
 * before the filters move, the forgetting factor is exp(-dt / memory), and the best filter is the
 * first of the largest weight. */
#include "drifter_bank.h"

void drifter_bank_init(drifter_bank *b)
{
    int i;
    for (i = 0; i < DRIFTER_EKF_KINDS; i++) {
        drifter_ekf_init(&b->filters[i], i);
        b->weights[i] = DR(0.0);
    }
    b->leader = 0;
}

const drifter_ekf *drifter_bank_lead(const drifter_bank *b)
{
    return &b->filters[b->leader];
}

#if DRIFTER_BANK
/* A filter's weight in the lead's decision [nats]: less random_prior for a random water's. */
static drifter_real bank_score(const drifter_bank *b, int i)
{
    return b->weights[i] - (b->filters[i].kind->water_std > DR(0.0) ? DR(DRIFTER_BANK_RANDOM_PRIOR) : DR(0.0));
}
#endif

void drifter_bank_update(drifter_bank *b, drifter_real t, drifter_real depth, drifter_real actuator,
                         drifter_real held)
{
    int i;
#if DRIFTER_BANK
    const drifter_ekf *lead = &b->filters[b->leader];
    /* Estimator.update's refusals are every filter's (the same t and held for all): a refused or
     * first update weighs nothing. */
    int advancing = lead->started && DR_ISFINITE(t) && DR_ISFINITE(held) && t - lead->t > DR(0.0);
    drifter_real dt = t - lead->t;
    drifter_real forget = !advancing ? DR(1.0) : dt == DR(DRIFTER_EKF_DT) ? DR(DRIFTER_BANK_FORGET_DT)
                                                                       : DR_EXP(-dt / DR(DRIFTER_BANK_MEMORY));
    int weighs = advancing && DR_FABS(lead->x[1]) < DR(DRIFTER_BANK_EVIDENCE_SPEED);
    int best = 0;
    /* EKFBank._advance gives its filters t as its own last time plus the step. */
    drifter_real at = advancing ? lead->t + dt : t;
#else
    drifter_real at = t;
#endif
    for (i = 0; i < DRIFTER_EKF_KINDS; i++) {
        drifter_ekf_update(&b->filters[i], at, depth, actuator, held, NULL);
#if DRIFTER_BANK
        if (weighs)
            b->weights[i] = forget * b->weights[i] + b->filters[i].log_likelihood;
#endif
    }
#if DRIFTER_BANK
    /* The lead is decided on the weights less the random water's prior. */
    for (i = 1; i < DRIFTER_EKF_KINDS; i++)
        if (bank_score(b, i) > bank_score(b, best))
            best = i;
    if (bank_score(b, best) > bank_score(b, b->leader) + DR(DRIFTER_BANK_MARGIN))
        b->leader = best;
#endif
}
