/* STM32F405/407 (1 MiB flash, 128 KiB SRAM1+SRAM2 at 0x20000000).
 *
 * Flash sectors 0-4 (16+16+16+16+64 KiB, 0x08000000-0x0801FFFF) take the code; sector 5
 * (128 KiB at 0x08020000) takes .fa_tables alone, so erasing and writing that sector replaces
 * the tables without touching the code (flexarm tables --hex 0x08020000). The budget of the
 * image (256 KiB flash, 32 KiB RAM) is checked by `make cross`, not here. */
MEMORY
{
    FLASH  (rx)  : ORIGIN = 0x08000000, LENGTH = 128K
    TABLES (r)   : ORIGIN = 0x08020000, LENGTH = 128K
    RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

FA_STACK_SIZE = 4K;
INCLUDE sections.ld
_estack = ADDR(.stack) + SIZEOF(.stack);
