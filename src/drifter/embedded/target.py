"""A generated pilot on an emulated STM32F405: its outputs, cost, flash, RAM and stack.

:func:`check_target` cross-compiles a pilot directory (what :func:`drifter.embedded.export`
writes) for the STM32F405 (Cortex-M4F at 168 MHz, 1 MB of flash, 128 KB of SRAM) with the
start-up file, linker script and measuring ``main`` of ``target/``, runs it on recorded
readings in QEMU's ``netduinoplus2`` machine, builds and runs the same ``main`` on the host,
and returns a :class:`TargetReport`: both runs' outputs (printed as the bits of their
``drifter_real``, so they compare exactly), the instructions of every step, the flash and
static RAM (``arm-none-eabi-size``) and the stack's high-water mark (the stack is painted at
reset). The stack is at the top of the SRAM, above the static data, or, when the two do
not fit there together, in the 64 KB of core-coupled memory (CCM).

The cost is counted by SysTick at the core clock. QEMU runs with ``-icount shift=0``: every
instruction advances the virtual clock by 1 ns, so SysTick counts 168 ticks per 1000
instructions and ``instructions = ticks * 1000 / 168`` (to within a tick, ~6 instructions).
It is the instruction count, not the cycle count of a real chip: a Cortex-M4 takes one or
more cycles per instruction (more for loads, branches, divisions and flash wait states).

The tools are the GNU Arm Embedded toolchain, newlib and QEMU (:data:`APT_PACKAGES`);
:func:`tools` says which are found.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from drifter.embedded import build

__all__ = ["APT_PACKAGES", "CORE_HZ", "TargetReport", "check_target", "install_line", "missing_tools_message",
           "tools", "write_readings"]

# What a Debian or Ubuntu machine (and CI) installs for check_target.
APT_PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm")
# The STM32F405's core clock [Hz], at which SysTick counts.
CORE_HZ = 168_000_000
# With -icount shift=0 an instruction is 1 ns of virtual time: SysTick ticks per 1000 instructions.
TICKS_PER_KILO_INSTRUCTION = CORE_HZ // 1_000_000
# The start-up file, linker script, measuring main and its host stubs, shipped with the package.
TARGET = resources.files("drifter.embedded") / "target"
TARGET_FILES = ("drifter_target.h", "host.c", "main.c", "startup.c", "stm32f405.ld")
READINGS = ("t", "depth", "actuator", "setpoint")
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
# Contraction into fused multiply-adds is off on both sides (it is already, under -std=c99):
# the host and the target then round every operation alike.
C_FLAGS = ("-O3", "-std=c99", "-ffp-contract=off")
WARNINGS = ("-pedantic", "-Wall", "-Wextra")
LINK_FLAGS = ("-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections")
STACK_SIZE = 32 * 1024
STACKS = ("auto", "sram", "ccm")
# Where a stack in the CCM ends: the top of the CCM, or of QEMU's stand-in for it (see stm32f405.ld).
_CCM_TOP, _QEMU_CCM_TOP = 0x10010000, 0x20030000
_CCM_SIZE = 64 * 1024
_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
_EXCEPTIONS = {2: "NMI", 3: "HardFault", 4: "MemManage", 5: "BusFault", 6: "UsageFault"}


def install_line() -> str:
    """The command that installs the tools on Debian or Ubuntu."""
    return "sudo apt-get update && sudo apt-get install -y " + " ".join(APT_PACKAGES)


def tools() -> dict[str, str | None]:
    """The paths of the tools :func:`check_target` runs, None for each one missing.

    Keys: ``arm-none-eabi-gcc``, ``arm-none-eabi-size``, ``qemu-system-arm`` and ``newlib``
    (the Cortex-M4F hard-float ``libm.a`` the cross compiler finds).
    """
    found: dict[str, str | None] = {name: shutil.which(name) for name in _TOOLS}
    found["newlib"] = None
    gcc = found["arm-none-eabi-gcc"]
    if gcc is not None:
        done = subprocess.run([gcc, *CPU_FLAGS, "-print-file-name=libm.a"], capture_output=True, text=True)
        path = done.stdout.strip()
        # Without newlib the compiler echoes the bare name back.
        if done.returncode == 0 and os.path.isabs(path) and os.path.exists(path):
            found["newlib"] = path
    return found


def missing_tools_message(found: Mapping[str, str | None] | None = None) -> str:
    """What is missing and the line that installs it; empty when nothing is."""
    found = tools() if found is None else found
    missing = [name if name != "newlib" else "newlib (libm.a for Cortex-M4F)"
               for name, path in found.items() if path is None]
    if not missing:
        return ""
    return f"missing {', '.join(missing)}: install the tools with\n    {install_line()}"


@dataclasses.dataclass
class TargetReport:
    """A pilot run on the emulated STM32F405 and on the host (see :func:`check_target`).

    Attributes
    ----------
    precision : {"double", "single"}
        The pilot's ``drifter_real``.
    target, host : ndarray
        Every step's output, on the target and on the host.
    max_difference : float
        ``max |target - host|`` (0 where both are NaN, inf where only one is).
    identical : bool
        The outputs are equal, every one (NaN equal to NaN).
    differing : int
        Steps whose outputs are not equal.
    instructions : ndarray
        Instructions of every ``drifter_pilot_step`` (the measurement's own subtracted).
    init_instructions : float
        Instructions of ``drifter_pilot_init``.
    flash_bytes : int
        Flash of the program: text + data, without the recorded readings.
    ram_bytes : int
        Static RAM: data + bss (the pilot's state, a static variable, included).
    readings_bytes : int
        Flash of the recorded readings (not counted in ``flash_bytes``).
    state_bytes : int
        ``sizeof(drifter_pilot)``.
    stack_bytes, stack_size : int
        The stack's high-water mark over the whole run and the stack's size [bytes].
    stack_region : str
        Where the stack is: ``"SRAM"`` (the top of it, above the static data) or ``"CCM"``.
    elapsed : float
        Wall-clock time of the emulation [s].
    warnings : str
        The compilers' warnings, if any.
    """

    precision: str
    target: np.ndarray
    host: np.ndarray
    max_difference: float
    identical: bool
    differing: int
    instructions: np.ndarray
    init_instructions: float
    flash_bytes: int
    ram_bytes: int
    readings_bytes: int
    state_bytes: int
    stack_bytes: int
    stack_size: int
    stack_region: str
    elapsed: float
    warnings: str = ""

    @property
    def samples(self) -> int:
        return len(self.target)

    @property
    def instructions_median(self) -> float:
        return float(np.median(self.instructions))

    @property
    def instructions_max(self) -> float:
        return float(np.max(self.instructions))

    def lines(self) -> list[str]:
        """A short printed report."""
        equal = ("equal to the host's, every one" if self.identical
                 else f"differ from the host's in {self.differing} steps, by up to {self.max_difference:.3g}")
        median, largest = self.instructions_median, self.instructions_max
        return [
            f"pilot on an emulated STM32F405 (QEMU netduinoplus2, {self.precision} precision), "
            f"{self.samples} steps",
            f"  outputs: {equal}",
            f"  instructions per step: median {median:,.0f}, max {largest:,.0f} "
            f"(at 168 MHz and one instruction a cycle: {median / CORE_HZ * 1e6:,.0f} us, "
            f"{largest / CORE_HZ * 1e6:,.0f} us); init {self.init_instructions:,.0f}",
            f"  flash {self.flash_bytes:,} B (text + data; the readings' {self.readings_bytes:,} B apart), "
            f"static RAM {self.ram_bytes:,} B (data + bss; the pilot's state {self.state_bytes:,} B)",
            f"  stack: {self.stack_bytes:,} B used of {self.stack_size:,} B in {self.stack_region} "
            "(high-water mark)",
        ]

    def __str__(self) -> str:
        return "\n".join(self.lines())


def _columns(readings: Any) -> np.ndarray:
    """``readings`` as an (n, 4) float array of t, depth, actuator, setpoint."""
    if isinstance(readings, Mapping):
        missing = [k for k in READINGS if k not in readings]
        if missing:
            raise ValueError(f"readings need {READINGS}; missing {missing}")
        columns = [np.asarray(readings[k], dtype=float).ravel() for k in READINGS]
    else:
        array = np.asarray(readings)
        if array.dtype.names is not None:
            missing = [k for k in READINGS if k not in array.dtype.names]
            if missing:
                raise ValueError(f"readings need the fields {READINGS}; missing {missing}")
            columns = [np.asarray(array[k], dtype=float).ravel() for k in READINGS]
        elif array.ndim == 2 and array.shape[1] == 4:
            columns = [np.asarray(array[:, i], dtype=float) for i in range(4)]
        else:
            raise ValueError("readings must be a mapping or structured array of t, depth, actuator, "
                             f"setpoint, or an (n, 4) array; got shape {array.shape}")
    n = len(columns[0])
    if any(len(c) != n for c in columns):
        raise ValueError(f"readings' columns differ in length: {[len(c) for c in columns]}")
    if n == 0:
        raise ValueError("readings hold no sample")
    return np.column_stack(columns)


def _literal(value: float) -> str:
    """A double as an exact C99 constant (hexadecimal)."""
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    return value.hex()


def write_readings(path: str | os.PathLike, readings: Any) -> Path:
    """Write ``drifter_readings.h``: the readings as an exact ``const double [n][4]``."""
    rows = _columns(readings)
    lines = ["/* drifter_readings.h: generated by drifter; recorded readings {t, depth, actuator, setpoint}",
             " * (NaN: missing), in hexadecimal so that they are exact. */",
             f"#define DRIFTER_READINGS_N {len(rows)}",
             "static const double drifter_readings[DRIFTER_READINGS_N][4] DRIFTER_READINGS_SECTION = {"]
    lines += ["    {" + ", ".join(_literal(float(x)) for x in row) + "}," for row in rows]
    lines += ["};", ""]
    path = Path(path)
    path.write_text("\n".join(lines))
    return path


def _run(command: list[str], what: str, **kwargs: Any) -> subprocess.CompletedProcess:
    done = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if done.returncode != 0:
        raise RuntimeError(f"{what} failed:\n{' '.join(command)}\n{done.stderr}{done.stdout}")
    return done


def _parse(text: str, where: str) -> dict[str, Any]:
    """The measuring main's lines (see target/main.c)."""
    out: dict[str, Any] = {"S": []}
    for line in text.splitlines():
        fields = line.split()
        if not fields or fields[0] not in ("P", "O", "I", "S", "M", "E", "F"):
            continue
        values = [int(f, 16) for f in fields[1:]] if fields[0] != "F" else [int(f) for f in fields[1:]]
        if fields[0] == "S":
            out["S"].append(values)
        else:
            out[fields[0]] = values
    if "F" in out:
        number = out["F"][0]
        name = _EXCEPTIONS.get(number, f"interrupt {number - 16}" if number >= 16 else "exception")
        raise RuntimeError(f"the pilot faulted {where}: exception {number} ({name}) after "
                           f"{len(out['S'])} steps")
    if "P" not in out or "E" not in out:
        tail = "\n".join(text.splitlines()[-5:])
        raise RuntimeError(f"the run {where} stopped before its end, after {len(out['S'])} steps:\n{tail}")
    return out


def _outputs(parsed: dict[str, Any]) -> np.ndarray:
    size = parsed["P"][0]
    dtype = np.dtype("<u8") if size == 8 else np.dtype("<u4")
    bits = np.array([s[1] for s in parsed["S"]], dtype=dtype)
    return bits.view("<f8" if size == 8 else "<f4").astype(float)


def _sizes(size_tool: str, elf: Path) -> tuple[int, int, int]:
    """Flash without the readings, static RAM and the readings' flash [bytes]."""
    berkeley = _run([size_tool, str(elf)], "arm-none-eabi-size").stdout.splitlines()[1].split()
    text, data, bss = (int(v) for v in berkeley[:3])
    sections = _run([size_tool, "-A", str(elf)], "arm-none-eabi-size -A").stdout
    match = re.search(r"^\.readings\s+(\d+)", sections, re.MULTILINE)
    readings = int(match.group(1)) if match else 0
    return text + data - readings, data + bss, readings


@functools.lru_cache(maxsize=4)
def _qemu_maps_ccm(qemu: str) -> bool:
    """Whether this QEMU's netduinoplus2 maps the CCM at 0x10000000 (8.0 and later do)."""
    done = subprocess.run([qemu, "-M", "netduinoplus2", "-display", "none", "-S", "-serial", "none",
                           "-monitor", "stdio"], input="info mtree\nquit\n", capture_output=True, text=True,
                          timeout=60)
    return re.search(r"^\s*0*10000000-", done.stdout, re.MULTILINE) is not None


def check_target(directory: str | os.PathLike, readings: Any, timeout: float = 300.0,
                 stack_size: int = STACK_SIZE, stack: str = "auto",
                 workdir: str | os.PathLike | None = None) -> TargetReport:
    """Run a generated pilot on an emulated STM32F405 and on the host, and measure it.

    Parameters
    ----------
    directory : path
        A pilot's C: ``drifter_pilot.h`` and ``.c`` files that build together.
    readings : mapping, structured array or (n, 4) array
        ``t`` [s], ``depth`` [m], ``actuator`` [unit], ``setpoint`` [m] of every step
        (NaN: a missing reading); other keys of a mapping are ignored.
    timeout : float
        Wall-clock limit of the emulation [s].
    stack_size : int
        The stack [bytes], a multiple of 8.
    stack : {"auto", "sram", "ccm"}
        Where the stack is: at the top of the 128 KB of SRAM, above the static data; in the
        64 KB of CCM (on a QEMU that maps none, the upper 64 KB of its 192 KB of SRAM stand
        in for it: the same size, another address); ``"auto"``: SRAM when the static data
        and the stack fit there together, else the CCM.
    workdir : path, optional
        Where to build (kept); a temporary directory by default (removed).

    Returns
    -------
    TargetReport

    Raises
    ------
    RuntimeError
        A tool is missing (with the line that installs it), a build fails (with the
        compiler's or linker's message), the emulation times out or stops early (a fault, a
        stack overflow: said).
    """
    found = tools()
    message = missing_tools_message(found)
    if message:
        raise RuntimeError(f"check_target needs the GNU Arm toolchain, newlib and QEMU; {message}")
    cc = build.compiler()
    if cc is None:
        raise RuntimeError("check_target compares with the host: no C compiler found (set $CC, or: "
                           "apt-get install gcc)")
    if stack_size <= 0 or stack_size % 8:
        raise ValueError(f"stack_size must be a positive multiple of 8, got {stack_size}")
    if stack not in STACKS:
        raise ValueError(f"stack must be one of {STACKS}, got {stack!r}")
    directory = Path(directory)
    if not (directory / "drifter_pilot.h").exists():
        raise FileNotFoundError(f"{directory} holds no pilot (no drifter_pilot.h)")
    rows = _columns(readings)
    run = _Run(directory, rows, found, cc, timeout, stack_size, stack)
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="drifter-target-") as tmp:
            return run(Path(tmp))
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    return run(workdir)


@dataclasses.dataclass
class _Run:
    """One check_target: build, emulate, run on the host, compare."""

    directory: Path
    rows: np.ndarray
    found: Mapping[str, str | None]
    cc: str
    timeout: float
    stack_size: int
    stack: str

    def __call__(self, work: Path) -> TargetReport:
        for name in TARGET_FILES:
            (work / name).write_text((TARGET / name).read_text())
        write_readings(work / "drifter_readings.h", self.rows)
        sources = sorted(str(p) for p in self.directory.glob("*.c"))
        includes = ["-I", str(self.directory), "-I", str(work)]
        elf = work / "pilot.elf"
        region, warnings = self._link(work, sources, includes, elf)

        host = work / "pilot-host"
        command = [self.cc, *C_FLAGS, *WARNINGS, "-DDRIFTER_TARGET_HOST", *includes, *sources,
                   str(work / "main.c"), str(work / "host.c"), "-o", str(host), "-lm"]
        warnings.append(_run(command, "building the pilot on the host").stderr.strip())
        flash, ram, readings_bytes = _sizes(str(self.found["arm-none-eabi-size"]), elf)

        target, elapsed = self._emulate(work, elf)
        done = subprocess.run([str(host)], capture_output=True, text=True, timeout=self.timeout)
        on_host = _parse(done.stdout, "on the host")

        outputs, reference = _outputs(target), _outputs(on_host)
        n = len(self.rows)
        if len(outputs) != n or len(reference) != n:
            raise RuntimeError(f"expected {n} steps, got {len(outputs)} on the target, "
                               f"{len(reference)} on the host")
        both_nan = np.isnan(outputs) & np.isnan(reference)
        with np.errstate(invalid="ignore"):
            difference = np.where(both_nan, 0.0, np.abs(outputs - reference))
        difference = np.where(np.isnan(difference), np.inf, difference)
        # Every measured interval includes one reading of the clock: O's ticks.
        overhead = target["O"][0]
        ticks = np.array([s[2] for s in target["S"]], dtype=float)
        per_kilo = TICKS_PER_KILO_INSTRUCTION
        return TargetReport(
            precision="double" if target["P"][0] == 8 else "single",
            target=outputs, host=reference,
            max_difference=float(difference.max()), identical=bool((difference == 0).all()),
            differing=int((difference != 0).sum()),
            instructions=np.maximum(ticks - overhead, 0.0) * 1000.0 / per_kilo,
            init_instructions=max(target["I"][0] - overhead, 0) * 1000.0 / per_kilo,
            flash_bytes=flash, ram_bytes=ram, readings_bytes=readings_bytes, state_bytes=int(target["P"][1]),
            stack_bytes=int(target["M"][0]), stack_size=int(target["M"][1]), stack_region=region,
            elapsed=elapsed, warnings="\n".join(w for w in warnings if w))

    def _link(self, work: Path, sources: list[str], includes: list[str], elf: Path) -> tuple[str, list[str]]:
        """Cross-compile and link; the stack's region and the compiler's warnings."""
        gcc = str(self.found["arm-none-eabi-gcc"])
        base = [gcc, *CPU_FLAGS, *C_FLAGS, *WARNINGS, "-ffunction-sections", "-fdata-sections", *includes,
                *sources, str(work / "main.c"), str(work / "startup.c"), "-T", str(work / "stm32f405.ld"),
                f"-Wl,--defsym=DRIFTER_STACK_SIZE={self.stack_size}", *LINK_FLAGS, "-lm", "-o", str(elf)]
        what = "cross-compiling the pilot for the STM32F405"
        if self.stack in ("auto", "sram"):
            done = subprocess.run(base, capture_output=True, text=True)
            if done.returncode == 0:
                return "SRAM", [done.stderr.strip()]
            together = "static RAM and the stack do not fit" in done.stderr
            if self.stack == "sram" or not together or self.stack_size > _CCM_SIZE:
                raise RuntimeError(f"{what} failed:\n{' '.join(base)}\n{done.stderr}{done.stdout}")
        if self.stack_size > _CCM_SIZE:
            raise ValueError(f"a stack in the CCM is at most {_CCM_SIZE} B, got stack_size={self.stack_size}")
        ccm = _qemu_maps_ccm(str(self.found["qemu-system-arm"]))
        top = _CCM_TOP if ccm else _QEMU_CCM_TOP
        done = _run([*base, f"-Wl,--defsym=DRIFTER_STACK_TOP={top:#x}"], what)
        return ("CCM" if ccm else "CCM (on this QEMU: the upper 64 KB of its SRAM)"), [done.stderr.strip()]

    def _emulate(self, work: Path, elf: Path) -> tuple[dict[str, Any], float]:
        """Run the ELF in QEMU: the parsed console and the wall-clock time [s]."""
        # The semihosting console goes to a file of its own: QEMU's stdout and stderr stay its own.
        console = work / "console.txt"
        command = [str(self.found["qemu-system-arm"]), "-M", "netduinoplus2", "-nographic",
                   "-monitor", "none", "-serial", "none", "-chardev", f"file,id=console,path={console}",
                   "-semihosting-config", "enable=on,target=native,chardev=console",
                   "-icount", "shift=0", "-kernel", str(elf)]
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=self.timeout,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as error:
            steps = console.read_text().count("\nS ") if console.exists() else 0
            raise RuntimeError(f"QEMU did not finish within {self.timeout:g} s (after {steps} of "
                               f"{len(self.rows)} steps):\n{' '.join(command)}") from error
        elapsed = time.perf_counter() - start
        target = _parse(console.read_text() if console.exists() else "", "on the target")
        if done.returncode != 0 and target["E"][0] == 0:
            raise RuntimeError(f"QEMU failed (status {done.returncode}):\n{' '.join(command)}\n{done.stderr}")
        if target["E"][0] == 1:
            raise RuntimeError(f"the pilot overflowed the {self.stack_size} B stack on the target "
                               "(pass a larger stack_size)")
        return target, elapsed
