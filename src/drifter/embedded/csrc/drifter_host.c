/* drifter: what a host program (Python's ctypes) needs beyond the pilot's API. */
#include "drifter_pilot.h"

size_t drifter_host_size(void);
void drifter_host_estimate(const drifter_pilot *p, drifter_real out[4]);
int drifter_host_failures(const drifter_pilot *p);

size_t drifter_host_size(void) { return sizeof(drifter_pilot); }

void drifter_host_estimate(const drifter_pilot *p, drifter_real out[4]) {
    drifter_ekf_estimate(drifter_bank_lead(&p->estimator), out);
}

int drifter_host_failures(const drifter_pilot *p) { return drifter_controller_failures(&p->controller); }
