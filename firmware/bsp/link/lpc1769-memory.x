/* LPC1769: 512 KB flash; the 32 KB local SRAM holds .data/.bss/stack. The two 16 KB AHB SRAM
   banks (0x2007C000, 0x20080000: contiguous, 32 KB) hold what a section `.ahbram` names: the
   IA's A* working memory (21.6 KB). The start-up code neither loads nor zeroes them: their
   owner initialises them (`pathfinding::Planner::init_zeroed`). */
MEMORY
{
  FLASH  : ORIGIN = 0x00000000, LENGTH = 512K
  RAM    : ORIGIN = 0x10000000, LENGTH = 32K
  AHBRAM : ORIGIN = 0x2007C000, LENGTH = 32K
}

SECTIONS
{
  .ahbram (NOLOAD) : ALIGN(4)
  {
    *(.ahbram .ahbram.*);
    . = ALIGN(4);
  } > AHBRAM
} INSERT AFTER .bss;
