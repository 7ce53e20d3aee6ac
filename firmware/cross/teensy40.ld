/* Teensy 4.0 (i.MX RT1062) memory map, as Teensyduino's imxrt1062.ld lays it out: 1984 KiB of
 * program flash, and RAM1 (512 KiB of FlexRAM shared by ITCM and DTCM in 32 KiB banks) where
 * the code runs from ITCM and the data and stack live in DTCM. The linker refuses an image that
 * outgrows a region; build.sh checks that ITCM and DTCM together fit RAM1. */
MEMORY
{
  ITCM  (rwx) : ORIGIN = 0x00000000, LENGTH = 512K
  DTCM  (rwx) : ORIGIN = 0x20000000, LENGTH = 512K
  FLASH (rx)  : ORIGIN = 0x60000000, LENGTH = 1984K
}

ENTRY(main)

SECTIONS
{
  .text : {
    *(.text*)
    *(.rodata*)
    KEEP(*(.init)) KEEP(*(.fini))
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array))
    __init_array_end = .;
  } > ITCM AT > FLASH

  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > ITCM AT > FLASH

  .data : { *(.data*) . = ALIGN(4); } > DTCM AT > FLASH

  .bss (NOLOAD) : {
    __bss_start__ = .;
    *(.bss*) *(COMMON)
    . = ALIGN(4);
    __bss_end__ = .;
    end = .;
  } > DTCM
}
