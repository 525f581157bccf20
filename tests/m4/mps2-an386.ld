/* Memory map of the MPS2 AN386 (Cortex-M4) as qemu-system-arm emulates it: 4 MiB of code
 * memory at 0 (the vectors and the image), 4 MiB of data memory at 0x20000000 (.data, .bss,
 * heap for newlib's stdio buffers, then a 64 KiB stack at the top). */
MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(reset_entry)

STACK_BYTES = 64K;

SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > CODE

  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    KEEP(*(.init))
    KEEP(*(.fini))
    . = ALIGN(4);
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
  } > CODE

  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE

  .data : ALIGN(4)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > DATA AT > CODE
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(4)
  {
    __bss_start = .;
    __bss_start__ = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    __bss_end = .;
    __bss_end__ = .;
  } > DATA

  /* newlib's sbrk grows the heap from `end` up to the stack. */
  . = ALIGN(8);
  PROVIDE(end = .);
  PROVIDE(_end = .);

  __stack_top = ORIGIN(DATA) + LENGTH(DATA);
  __stack_limit = __stack_top - STACK_BYTES;
  ASSERT(__stack_limit >= end, "no room for the stack")
}
