/* Output sections common to every Cortex-M4 image (included by stm32f4.ld and mps2-an386.ld,
 * which define the memory regions FLASH, TABLES and RAM and the stack size FA_STACK_SIZE).
 *
 * .fa_tables holds every fa_table_t and its data (tables/ *.c, section attribute
 * FA_TABLE_SECTION) in its own region, so it can be flashed apart from the code. The table
 * directory (tables/fa_tables_index.c, the array fa_tables[] of pointers indexed by id - 1,
 * input section .fa_tables.index) comes first, at the region's origin: a firmware that reads it there finds tables that were
 * re-flashed without relinking the code. */
ENTRY(Reset_Handler)

SECTIONS
{
    .isr_vector : ALIGN(512) { KEEP(*(.isr_vector)) } > FLASH

    .text : ALIGN(4)
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        KEEP(*(.init))
        KEEP(*(.fini))
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : ALIGN(4) { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .init_array : ALIGN(4)
    {
        PROVIDE_HIDDEN(__preinit_array_start = .);
        KEEP(*(.preinit_array))
        PROVIDE_HIDDEN(__preinit_array_end = .);
        PROVIDE_HIDDEN(__init_array_start = .);
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
        PROVIDE_HIDDEN(__init_array_end = .);
        PROVIDE_HIDDEN(__fini_array_start = .);
        KEEP(*(SORT(.fini_array.*)))
        KEEP(*(.fini_array))
        PROVIDE_HIDDEN(__fini_array_end = .);
    } > FLASH

    .fa_tables : ALIGN(4)
    {
        __fa_tables_start = .;
        KEEP(*(.fa_tables.index))
        KEEP(*(.fa_tables))
        . = ALIGN(4);
        __fa_tables_end = .;
    } > TABLES

    .data : ALIGN(4)
    {
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    /* newlib's _sbrk grows the heap from `end` toward the stack. */
    PROVIDE(end = _ebss);
    PROVIDE(_end = _ebss);

    .stack (NOLOAD) : ALIGN(8)
    {
        _sstack = .;
        . += FA_STACK_SIZE;
        . = ALIGN(8);
    } > RAM

    /DISCARD/ : { *(.note.GNU-stack) }

    .ARM.attributes 0 : { *(.ARM.attributes) }
}
