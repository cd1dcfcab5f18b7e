/* main.c: run a generated pilot on recorded readings and print each step's output and cost.
 *
 * Built twice from the same source: for the STM32F405 with startup.c (cost in SysTick
 * ticks, output through semihosting) and on a workstation with host.c (no cost), so the
 * two runs' outputs can be compared exactly. drifter_readings.h (generated) holds the
 * readings, DRIFTER_READINGS_N rows of {t [s], depth [m], actuator [unit], setpoint [m]}
 * with NaN for a missing reading. Every number printed is hexadecimal, the outputs as the
 * bits of their drifter_real, so nothing is lost in a conversion. Lines:
 *
 *   P <sizeof drifter_real> <sizeof drifter_pilot> <samples> <clock Hz>
 *   O <ticks of an empty measurement>     (what every measured interval includes)
 *   I <ticks of drifter_pilot_init>
 *   S <sample> <output bits> <ticks of drifter_pilot_step>
 *   M <stack bytes used> <stack bytes>
 *   E <status>                             (0: success, 1: the stack overflowed)
 */
#include <stdint.h>
#include <string.h>

#include "drifter_pilot.h"
#include "drifter_target.h"

#ifdef DRIFTER_TARGET_HOST
#define DRIFTER_READINGS_SECTION
#else
/* Their own output section (stm32f405.ld), so the program's flash is told from theirs. */
#define DRIFTER_READINGS_SECTION __attribute__((section(".readings")))
#endif
#include "drifter_readings.h"

/* The pilot's state: static, so it counts in the static RAM (.bss), not in the stack. */
static drifter_pilot pilot;

static char *put_hex(char *out, uint64_t value, int digits)
{
    static const char hex[] = "0123456789abcdef";
    int i;
    for (i = digits - 1; i >= 0; --i) {
        *out++ = hex[(value >> (4 * i)) & 0xFu];
    }
    return out;
}

/* value in hexadecimal without leading zeros. */
static char *put_number(char *out, uint64_t value)
{
    int digits = 1;
    while (digits < 16 && (value >> (4 * digits)) != 0u) {
        ++digits;
    }
    return put_hex(out, value, digits);
}

static uint64_t real_bits(drifter_real value)
{
    if (sizeof(drifter_real) == sizeof(uint64_t)) {
        uint64_t bits;
        memcpy(&bits, &value, sizeof bits);
        return bits;
    } else {
        uint32_t bits;
        memcpy(&bits, &value, sizeof bits);
        return bits;
    }
}

static void put_line(char tag, const uint64_t *values, int count, const int *digits)
{
    char line[96];
    char *at = line;
    int i;
    *at++ = tag;
    for (i = 0; i < count; ++i) {
        *at++ = ' ';
        at = digits[i] > 0 ? put_hex(at, values[i], digits[i]) : put_number(at, values[i]);
    }
    *at++ = '\n';
    *at = '\0';
    drifter_target_write(line);
}

int main(void)
{
    static const int plain[4] = {0, 0, 0, 0};
    int output_digits[3] = {0, 2 * (int)sizeof(drifter_real), 0};
    uint64_t values[4];
    uint64_t start, stop, empty;
    uint32_t used, size;
    long i;
    int status;

    values[0] = sizeof(drifter_real);
    values[1] = sizeof(drifter_pilot);
    values[2] = DRIFTER_READINGS_N;
    values[3] = drifter_target_clock_hz();
    put_line('P', values, 4, plain);

    start = drifter_target_ticks();
    stop = drifter_target_ticks();
    empty = stop - start;
    put_line('O', &empty, 1, plain);

    start = drifter_target_ticks();
    drifter_pilot_init(&pilot);
    stop = drifter_target_ticks();
    values[0] = stop - start;
    put_line('I', values, 1, plain);

    for (i = 0; i < DRIFTER_READINGS_N; ++i) {
        const double *row = drifter_readings[i];
        drifter_real target;
        start = drifter_target_ticks();
        target = drifter_pilot_step(&pilot, (drifter_real)row[0], (drifter_real)row[1],
                                    (drifter_real)row[2], (drifter_real)row[3]);
        stop = drifter_target_ticks();
        values[0] = (uint64_t)i;
        values[1] = real_bits(target);
        values[2] = stop - start;
        put_line('S', values, 3, output_digits);
    }

    used = drifter_target_stack_used();
    size = drifter_target_stack_size();
    values[0] = used;
    values[1] = size;
    put_line('M', values, 2, plain);
    /* A stack whose last painted word is gone has (probably) overflowed into .bss. */
    status = (size != 0u && used >= size) ? 1 : 0;
    values[0] = (uint64_t)status;
    put_line('E', values, 1, plain);
    return status;
}
