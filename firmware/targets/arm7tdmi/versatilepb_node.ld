/*
 * versatilepb_node.ld - a node program on QEMU's versatilepb (ARM7TDMI code
 * on its ARMv4T core).  The board's SDRAM starts at 0 with the exception
 * vectors; the regions are the node's budget, not the board's: 64 KB of
 * code, as on the Cortex-M3 board, and 32 KB of RAM, an LPC2148's main
 * SRAM (the ARM7TDMI takes its interrupts on a stack of their own, which
 * the Cortex-M3's 16 KB leaves no room for), so a node that outgrows them
 * fails to link.  The 1 KB NVRAM region stands for the robot's
 * non-volatile storage: a COPY (not allocated) section, which a loader
 * provisions (QEMU: -device loader,file=nv.bin,addr=0x00100000).  QEMU's
 * -kernel loads the ELF where it is linked, so .data is in RAM as loaded.
 */
MEMORY
{
    CODE  (rx)  : ORIGIN = 0x00000000, LENGTH = 64K
    RAM   (rwx) : ORIGIN = 0x00010000, LENGTH = 32K
    NVRAM (rw)  : ORIGIN = 0x00100000, LENGTH = 1K
}

STACK_SIZE = 1536;
IRQ_STACK_SIZE = 256;
ENTRY(vpb_vectors)

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        KEEP(*(.rodata.hal_stack_paint)) /* read by the harness (hal_mcu.c) */
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > CODE

    .data :
    {
        . = ALIGN(4);
        *(.data .data.*)
        . = ALIGN(4);
    } > RAM

    .bss (NOLOAD) :
    {
        vpb_bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        vpb_bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        hal_stack_bottom = .;
        . = . + STACK_SIZE;
        hal_stack_top = .;
        . = . + IRQ_STACK_SIZE;
        vpb_irq_stack_top = .;
    } > RAM

    .nvram (COPY) :
    {
        *(.nvram)
    } > NVRAM
}
