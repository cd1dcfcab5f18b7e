/* host.c: drifter_target.h on a workstation: standard output and exit; no cost or stack. */
#include <stdio.h>
#include <stdlib.h>

#include "drifter_target.h"

uint64_t drifter_target_ticks(void) { return 0u; }

void drifter_target_write(const char *text) { fputs(text, stdout); }

void drifter_target_exit(int status)
{
    fflush(stdout);
    exit(status);
}

uint32_t drifter_target_stack_used(void) { return 0u; }

uint32_t drifter_target_stack_size(void) { return 0u; }

uint32_t drifter_target_clock_hz(void) { return 0u; }
