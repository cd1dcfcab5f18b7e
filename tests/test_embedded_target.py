"""A pilot on an emulated STM32F405 (QEMU netduinoplus2): outputs, cost, flash, RAM and stack.

The pilot here is a small one written for the test, with the generated pilot's API: a
filter of the depth readings (a missing one holds it), a square root, a stack array, a
loop of multiply-adds whose length is the actuator reading (so the cost of one iteration
can be measured), and, for a negative setpoint, an exponential.
"""

import numpy as np
import pytest

from drifter.embedded import build, target

MISSING = target.missing_tools_message()
needs_tools = pytest.mark.skipif(bool(MISSING) or build.compiler() is None,
                                 reason=MISSING or "no host C compiler (apt-get install gcc)")

WORK = 64  # reals in the step's stack array

HEADER = """#ifndef DRIFTER_PILOT_H
#define DRIFTER_PILOT_H
#include "drifter_common.h"
typedef struct {
    drifter_real level, speed;
    drifter_real history[DRIFTER_TEST_STATE]; /* a state as large as the test asks */
    int steps;
} drifter_pilot;
void drifter_pilot_init(drifter_pilot *p);
drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m);
#endif
"""

SOURCE = """#include "drifter_pilot.h"

void drifter_pilot_init(drifter_pilot *p)
{
    p->level = DR(0.0);
    p->speed = DR(0.0);
    p->steps = 0;
}

/* n multiply-adds: 5 instructions an iteration in single precision (vmul, vadd, adds, cmp, bne). */
static drifter_real multiply_adds(drifter_real acc, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        acc = acc * DR(0.999) + DR(0.001);
    }
    return acc;
}

drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m)
{
    drifter_real work[DRIFTER_TEST_WORK];
    drifter_real out;
    int i, n = (DR_ISFINITE(actuator_unit) && actuator_unit > DR(0.0)) ? (int)actuator_unit : 0;
    if (DR_ISFINITE(depth_m)) {
        p->level += DR(0.2) * (depth_m - p->level);
    }
    work[0] = p->level + t * DR(1e-3);
    for (i = 1; i < DRIFTER_TEST_WORK; ++i) {
        work[i] = work[i - 1] * DR(0.5) + p->level / (drifter_real)(i + 1);
    }
    p->speed = work[p->steps % DRIFTER_TEST_WORK];
    p->history[p->steps % DRIFTER_TEST_STATE] = p->speed;
    out = DR_SQRT(DR_FABS(setpoint_m - p->level)) / (DR(1.0) + p->level * p->level)
          + multiply_adds(p->speed, n) * DR(1e-3);
    if (setpoint_m < DR(0.0)) {
        out = DR_EXP(out * DR(-0.5));
    }
    p->steps++;
    return out;
}
"""


def write_pilot(directory, precision="double", source=SOURCE, state=1):
    build.copy_sources(["drifter_common.h"], directory)
    constants = {"DRIFTER_TEST_WORK": WORK, "DRIFTER_TEST_STATE": state}
    build.write_config(directory / "drifter_config.h", constants, precision)
    (directory / "drifter_pilot.h").write_text(HEADER)
    (directory / "drifter_pilot.c").write_text(source)
    return directory


def readings(n=120, loop=2000):
    """Half the steps run the loop ``loop`` times, half not at all; the last third's setpoint is negative."""
    t = np.arange(n, dtype=float)
    depth = 10.0 * np.sin(t / 10.0) + 0.01 * t
    depth[3::7] = np.nan
    actuator = np.where(np.arange(n) % 2 == 1, float(loop), 0.0)
    setpoint = np.where(t < 2 * n // 3, 20.0, -20.0)
    return {"t": t, "depth": depth, "actuator": actuator, "setpoint": setpoint}


@needs_tools
@pytest.mark.parametrize("precision", ["double", "single"])
def test_target_equals_host_and_is_measured(tmp_path, precision):
    data = readings()
    report = target.check_target(write_pilot(tmp_path, precision), data, timeout=60)
    assert report.precision == precision
    assert report.samples == len(data["t"])
    exact = data["setpoint"] > 0
    # Arithmetic and the square root are correctly rounded on both: bit for bit.
    np.testing.assert_array_equal(report.target[exact], report.host[exact])
    # exp is newlib's on the target and the host's libm's there: within an ulp or two (measured: 1).
    eps = np.finfo(np.float64 if precision == "double" else np.float32).eps
    np.testing.assert_allclose(report.target[~exact], report.host[~exact], rtol=4 * eps, atol=0)
    assert np.isfinite(report.target).all()
    assert report.max_difference <= 4 * eps

    # The loop's cost: 5 instructions an iteration in single precision (measured 5.0); in
    # double, a soft-float multiply and add (__aeabi_dmul, __aeabi_dadd) each.
    looped = data["actuator"] > 0
    per_iteration = (np.median(report.instructions[looped]) - np.median(report.instructions[~looped])) / 2000
    if precision == "single":
        assert 4.5 <= per_iteration <= 5.5
    else:
        assert 30 <= per_iteration <= 300
    assert (report.instructions > 0).all()
    assert report.instructions_max >= report.instructions_median > 0

    real = 8 if precision == "double" else 4
    assert report.state_bytes == 3 * real + 4 + (4 if precision == "double" else 0)
    assert 1000 < report.flash_bytes < 64 * 1024
    assert report.state_bytes <= report.ram_bytes < 4 * 1024
    assert report.readings_bytes == 32 * report.samples
    # The step's stack array is on the stack: the mark is above it and below the stack's size.
    assert WORK * real < report.stack_bytes < report.stack_size == target.STACK_SIZE
    assert report.stack_region == "SRAM"
    text = str(report)
    assert "instructions per step" in text and "stack" in text


@needs_tools
def test_a_state_too_large_for_sram_with_the_stack_puts_the_stack_in_ccm(tmp_path):
    # 15,000 doubles: 120 KB of state leave no room for a 32 KB stack in the 128 KB of SRAM.
    pilot = write_pilot(tmp_path, state=15_000)
    with pytest.raises(RuntimeError, match="static RAM and the stack do not fit in the 128 KB of SRAM"):
        target.check_target(pilot, readings(8), stack="sram")
    report = target.check_target(pilot, readings(8))
    assert report.stack_region.startswith("CCM")
    assert report.ram_bytes > 120_000 and report.identical
    assert WORK * 8 < report.stack_bytes < report.stack_size
    with pytest.raises(RuntimeError, match="does not fit in the 128 KB of SRAM|region .RAM. overflowed"):
        target.check_target(write_pilot(tmp_path / "larger", state=17_000), readings(8))


@needs_tools
def test_a_build_error_is_the_compiler_s_message(tmp_path):
    pilot = write_pilot(tmp_path, source=SOURCE.replace("p->steps++;", "p->steps++ this is not C;"))
    with pytest.raises(RuntimeError, match="cross-compiling.*\n.*\n.*error"):
        target.check_target(pilot, readings(4))


@needs_tools
def test_a_stack_overflow_and_a_timeout_are_said(tmp_path):
    pilot = write_pilot(tmp_path / "stack")
    with pytest.raises(RuntimeError, match="overflowed the 256 B stack"):
        target.check_target(pilot, readings(4), stack_size=256)
    spin = SOURCE.replace("p->steps++;", "{ volatile int spin = 1; while (spin) { } }")
    with pytest.raises(RuntimeError, match="QEMU did not finish within 0.5 s"):
        target.check_target(write_pilot(tmp_path / "spin", source=spin), readings(4), timeout=0.5)


@needs_tools
def test_a_fault_is_said(tmp_path):
    # An undefined instruction: a UsageFault, escalated to a HardFault (the start-up enables no other).
    bad = SOURCE.replace("p->steps++;", "p->steps++;\n#ifdef __arm__\n__asm__ volatile(\"udf #0\");\n#endif")
    with pytest.raises(RuntimeError, match=r"faulted on the target: exception 3 \(HardFault\) after 0 steps"):
        target.check_target(write_pilot(tmp_path, source=bad), readings(4))


def test_missing_tools_say_what_to_install(tmp_path, monkeypatch):
    found = {"arm-none-eabi-gcc": "/usr/bin/arm-none-eabi-gcc", "arm-none-eabi-size": None,
             "qemu-system-arm": None, "newlib": None}
    monkeypatch.setattr(target, "tools", lambda: found)
    line = "apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
    assert line in target.missing_tools_message(found)
    with pytest.raises(RuntimeError, match="missing arm-none-eabi-size, qemu-system-arm") as error:
        target.check_target(tmp_path, readings(4))
    assert line in str(error.value)


def test_readings_are_written_exactly(tmp_path):
    data = readings(8)
    path = target.write_readings(tmp_path / "drifter_readings.h", data)
    text = path.read_text()
    assert "#define DRIFTER_READINGS_N 8" in text and "NAN" in text
    rows = np.array([[0.01, 1.0, 2.0, 3.0]])
    assert (0.01).hex() in target.write_readings(tmp_path / "r.h", rows).read_text()
    with pytest.raises(ValueError, match="missing"):
        target.write_readings(tmp_path / "x.h", {"t": [0.0]})
