/*
 * bench/arm7/versatilepb.ld - memory map of the ARM Versatile/PB as QEMU's
 * -M versatilepb models it: SDRAM from 0x00000000 (128 MB by default), the
 * exception vectors at its start.  QEMU's -kernel loads the ELF where it is
 * linked and starts it at its entry (arm7_vectors, ARM state, SVC mode).
 */
ENTRY(arm7_vectors)

MEMORY
{
    RAM (rwx) : ORIGIN = 0x00000000, LENGTH = 8M
}

__stack_size = 64K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > RAM

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > RAM

    .data :
    {
        . = ALIGN(4);
        *(.data .data.*)
        . = ALIGN(4);
    } > RAM

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_bottom = .;
        . += __stack_size;
        __stack_top = .;
        . += 1K;
        __fault_stack_top = .;  /* arm7_fault's (startup.c) */
    } > RAM
}
