/* stm32f405.ld: the STM32F405RG's memory (RM0090, section 2.3): 1 MB of flash at 0x08000000,
 * 128 KB of SRAM (SRAM1 + SRAM2) at 0x20000000 and 64 KB of core-coupled memory (CCM) at
 * 0x10000000.
 *
 * .data and .bss live in SRAM. The stack, DRIFTER_STACK_SIZE bytes (default 32 KB), ends at
 * DRIFTER_STACK_TOP: by default the top of SRAM, above .bss; or the top of the CCM
 * (-Wl,--defsym=DRIFTER_STACK_TOP=0x10010000), which leaves all of SRAM to static data.
 * QEMU's netduinoplus2 before 8.0 maps no CCM but 192 KB of SRAM at 0x20000000: there the
 * upper 64 KB of it, DRIFTER_STACK_TOP=0x20030000, stands in for the CCM. The stack is no
 * section, only the symbols _stack_bottom and _stack_top, so that arm-none-eabi-size's
 * data + bss is the static RAM alone. The recorded readings have their own output section,
 * .readings, so that their flash can be told from the program's. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
    CCM (rw)   : ORIGIN = 0x10000000, LENGTH = 64K
}

DRIFTER_STACK_SIZE = DEFINED(DRIFTER_STACK_SIZE) ? DRIFTER_STACK_SIZE : 32K;
_stack_top = DEFINED(DRIFTER_STACK_TOP) ? DRIFTER_STACK_TOP : ORIGIN(RAM) + LENGTH(RAM);
_stack_bottom = _stack_top - DRIFTER_STACK_SIZE;

SECTIONS
{
    .isr_vector : ALIGN(4)
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text : ALIGN(4)
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
        . = ALIGN(4);
    } > FLASH

    .readings : ALIGN(8)
    {
        KEEP(*(.readings .readings.*))
    } > FLASH

    /* Unwinding tables of libgcc's and newlib's objects. */
    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    _sidata = LOADADDR(.data);
    .data : ALIGN(8)
    {
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) : ALIGN(8)
    {
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    /DISCARD/ : { *(.init) *(.fini) *(.preinit_array) *(.init_array) *(.fini_array) }
}

ASSERT(_ebss <= ORIGIN(RAM) + LENGTH(RAM), "static RAM (data + bss) does not fit in the 128 KB of SRAM")
ASSERT(_stack_top != ORIGIN(RAM) + LENGTH(RAM) || _ebss <= _stack_bottom,
       "static RAM and the stack do not fit in the 128 KB of SRAM")
ASSERT(_stack_top == ORIGIN(RAM) + LENGTH(RAM) || DRIFTER_STACK_SIZE <= 64K,
       "a stack in the CCM is at most 64 KB")
ASSERT((_stack_bottom % 8) == 0, "the stack must be 8-byte aligned")
