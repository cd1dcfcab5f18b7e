/* drifter_target.h: what the measuring main needs from the machine it runs on.
 *
 * startup.c implements it on the STM32F405 (SysTick ticks, semihosting output and exit,
 * the painted stack's high-water mark); host.c implements it on a workstation, so that the
 * same main prints the same outputs there and the two runs compare bit for bit. */
#ifndef DRIFTER_TARGET_H
#define DRIFTER_TARGET_H

#include <stdint.h>

/* Core clock ticks since start-up (0 on the host: the cost is the target's). */
uint64_t drifter_target_ticks(void);
/* Write a NUL-terminated string to the host's standard output. */
void drifter_target_write(const char *text);
/* Stop with a status (0: success); does not return. */
void drifter_target_exit(int status);
/* Bytes of the stack ever used (the painted region's high-water mark) and its size. */
uint32_t drifter_target_stack_used(void);
uint32_t drifter_target_stack_size(void);
/* Core clock [Hz]: ticks per second. */
uint32_t drifter_target_clock_hz(void);

#endif /* DRIFTER_TARGET_H */
