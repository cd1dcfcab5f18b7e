/* startup.c: start-up of the STM32F405 (Cortex-M4F) for measuring the pilot.
 *
 * The reset handler enables the FPU (CPACR) before any floating-point instruction can run,
 * paints the whole stack with DRIFTER_STACK_PAINT (so its high-water mark can be read at
 * the end), copies .data from flash, zeroes .bss, starts SysTick and calls main. SysTick
 * runs at the core clock with the largest reload, 0xFFFFFF; its handler counts the
 * wrap-arounds, so drifter_target_ticks() is a 64-bit count of core clock ticks. Output
 * and exit go through Arm semihosting (bkpt 0xab), which QEMU serves with
 * -semihosting-config enable=on,target=native. Any fault prints its exception number
 * and stops with a failure status rather than hanging. */
#include <stdint.h>

#include "drifter_target.h"

#define DRIFTER_CORE_HZ 168000000u
#define DRIFTER_STACK_PAINT 0xA5A5A5A5u
#define DRIFTER_SYSTICK_RELOAD 0xFFFFFFu

/* SysTick and the System Control Block (Armv7-M Architecture Reference Manual, B3.2, B3.3). */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 0x1u
#define SYST_CSR_TICKINT 0x2u
#define SYST_CSR_CLKSOURCE 0x4u /* the processor clock, not the external reference */

/* Semihosting operations and the exception reasons SYS_EXIT takes on AArch32. */
#define SEMIHOSTING_SYS_WRITE0 0x04
#define SEMIHOSTING_SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026
#define ADP_STOPPED_RUNTIME_ERROR_UNKNOWN 0x20023

/* From the linker script. */
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _stack_bottom, _stack_top;

int main(void);
void Reset_Handler(void);
void drifter_start(void);
void drifter_fault(void);
void SysTick_Handler(void);

/* SysTick wrap-arounds: written only by SysTick_Handler. */
static volatile uint32_t systick_wraps;

static int semihost(int operation, const void *argument)
{
    register int r0 __asm__("r0") = operation;
    register const void *r1 __asm__("r1") = argument;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void drifter_target_write(const char *text) { (void)semihost(SEMIHOSTING_SYS_WRITE0, text); }

void drifter_target_exit(int status)
{
    /* On AArch32 SYS_EXIT takes the reason itself in r1: QEMU exits 0 for
     * ApplicationExit and 1 for any other reason; main prints the status itself. */
    for (;;) {
        (void)semihost(SEMIHOSTING_SYS_EXIT,
                       (const void *)(uintptr_t)(status == 0 ? ADP_STOPPED_APPLICATION_EXIT
                                                             : ADP_STOPPED_RUNTIME_ERROR_UNKNOWN));
    }
}

uint64_t drifter_target_ticks(void)
{
    uint32_t wraps, count;
    /* Read the wrap count on both sides of the counter: if SysTick wrapped (and its
     * handler ran) in between, read again, so count and wraps belong together. */
    do {
        wraps = systick_wraps;
        count = SYST_CVR;
    } while (wraps != systick_wraps);
    return ((uint64_t)wraps << 24) + (uint64_t)(DRIFTER_SYSTICK_RELOAD - count);
}

uint32_t drifter_target_stack_used(void)
{
    const uint32_t *word = &_stack_bottom;
    while (word < &_stack_top && *word == DRIFTER_STACK_PAINT) {
        ++word;
    }
    return (uint32_t)((uintptr_t)&_stack_top - (uintptr_t)word);
}

uint32_t drifter_target_stack_size(void)
{
    return (uint32_t)((uintptr_t)&_stack_top - (uintptr_t)&_stack_bottom);
}

uint32_t drifter_target_clock_hz(void) { return DRIFTER_CORE_HZ; }

void SysTick_Handler(void) { systick_wraps = systick_wraps + 1u; }

static void write_number(char *out, uint32_t value)
{
    char digits[11];
    int n = 0, i = 0;
    do {
        digits[n++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value != 0u);
    while (n > 0) {
        out[i++] = digits[--n];
    }
    out[i] = '\0';
}

void drifter_fault(void)
{
    char line[32] = "F ";
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    write_number(line + 2, ipsr & 0x1FFu);
    drifter_target_write(line);
    drifter_target_write("\n");
    drifter_target_exit(3);
}

/* The reset handler must not touch the stack before painting it, nor run a floating-point
 * instruction before CPACR grants the FPU: hence assembly, then C in drifter_start. */
__attribute__((naked)) void Reset_Handler(void)
{
    __asm__ volatile(
        "ldr r0, =0xE000ED88\n\t"      /* CPACR */
        "ldr r1, [r0]\n\t"
        "orr r1, r1, #0x00F00000\n\t"  /* CP10 and CP11: full access */
        "str r1, [r0]\n\t"
        "dsb\n\t"
        "isb\n\t"
        "ldr r0, =_stack_bottom\n\t"
        "ldr r1, =_stack_top\n\t"
        "ldr r2, =0xA5A5A5A5\n\t"      /* DRIFTER_STACK_PAINT */
        "1:\n\t"
        "cmp r0, r1\n\t"
        "bhs 2f\n\t"
        "str r2, [r0], #4\n\t"
        "b 1b\n\t"
        "2:\n\t"
        "ldr r0, =_stack_top\n\t"
        "mov sp, r0\n\t"
        "b drifter_start\n\t"
        ".ltorg\n\t");
}

void drifter_start(void)
{
    uint32_t *from = &_sidata, *to = &_sdata;
    while (to < &_edata) {
        *to++ = *from++;
    }
    for (to = &_sbss; to < &_ebss; ++to) {
        *to = 0u;
    }
    SYST_RVR = DRIFTER_SYSTICK_RELOAD;
    SYST_CVR = 0u; /* any write clears the counter: it starts from the reload */
    SYST_CSR = SYST_CSR_CLKSOURCE | SYST_CSR_TICKINT | SYST_CSR_ENABLE;
    drifter_target_exit(main());
}

/* The vector table: the initial stack pointer, then the 15 system exceptions and the
 * STM32F405's 82 interrupts (RM0090, table 61); all but reset and SysTick are faults,
 * and the reserved entries are 0. */
#define F drifter_fault
#define F8 F, F, F, F, F, F, F, F
typedef void (*drifter_vector)(void);
typedef struct {
    uint32_t *stack_top;
    drifter_vector handlers[15 + 82];
} drifter_vector_table;
__attribute__((section(".isr_vector"), used)) const drifter_vector_table drifter_vectors = {
    &_stack_top,
    {Reset_Handler, F, F, F, F, F, 0, 0, 0, 0, F, F, 0, F, SysTick_Handler,
     F8, F8, F8, F8, F8, F8, F8, F8, F8, F8, F, F},
};
#undef F8
#undef F
