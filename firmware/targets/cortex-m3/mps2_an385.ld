/*
 * mps2_an385.ld - SwarmBot node on QEMU's mps2-an385 (Cortex-M3).
 *
 * The regions are the node's budget, not the board's (4 MB each): 64 KB of
 * code and 16 KB of RAM, so a node that outgrows them fails to link.  The
 * 1 KB NVRAM region stands for the robot's non-volatile storage (EEPROM or
 * FRAM on a real board); it is not part of the RAM budget.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 64K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 16K
    NVRAM (rw)  : ORIGIN = 0x20100000, LENGTH = 1K
}

STACK_SIZE = 1536;
ENTRY(cm3_reset)

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx*)
    } > FLASH

    .data :
    {
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        . = . + STACK_SIZE;
        _estack = .;
    } > RAM

    .nvram (NOLOAD) :
    {
        *(.nvram)
    } > NVRAM
}
