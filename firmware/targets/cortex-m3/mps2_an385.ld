/*
 * mps2_an385.ld - SwarmBot node on QEMU's mps2-an385 (Cortex-M3).
 *
 * The regions are the node's budget, not the board's (4 MB each): 64 KB of
 * code and 16 KB of RAM, so a node that outgrows them fails to link.  The
 * 1 KB NVRAM region stands for the robot's non-volatile storage (EEPROM or
 * FRAM on a real board); it is not part of the RAM budget.  It is a COPY
 * (not allocated) section: no program header covers it, so loading the ELF
 * leaves it alone and a loader can provision it (QEMU: -device loader,
 * file=nv.bin,addr=0x20100000), as a flashing tool writes the EEPROM.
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
        KEEP(*(.rodata.hal_stack_paint)) /* read by the harness (hal_mcu.c) */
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
        cm3_data_start = .;
        *(.data*)
        . = ALIGN(4);
        cm3_data_end = .;
    } > RAM AT > FLASH
    cm3_data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        cm3_bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        cm3_bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        hal_stack_bottom = .;
        . = . + STACK_SIZE;
        hal_stack_top = .;
    } > RAM

    .nvram (COPY) :
    {
        *(.nvram)
    } > NVRAM
}
