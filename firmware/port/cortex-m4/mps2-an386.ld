/* QEMU's mps2-an386 (Cortex-M4F): 4 MiB code SRAM at 0x0 (booted from there, like flash),
 * 4 MiB data SRAM at 0x20000000. Used for the Unity tests under semihosting; the stack sits at
 * the top of RAM and newlib's heap (stdio buffers) grows up from the end of .bss. */
MEMORY
{
    FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 3M
    TABLES (r)   : ORIGIN = 0x00300000, LENGTH = 1M
    RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

FA_STACK_SIZE = 64K;
INCLUDE sections.ld
_estack = ORIGIN(RAM) + LENGTH(RAM);
