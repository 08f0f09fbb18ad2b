/* LPC1769: 512 KB flash; the 32 KB local SRAM holds .data/.bss/stack. The two 16 KB AHB SRAM
   banks (0x2007C000, 0x20080000) are left for DMA buffers. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM   : ORIGIN = 0x10000000, LENGTH = 32K
}
