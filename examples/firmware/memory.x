/* QEMU `mps2-an386` (Arm MPS2 FPGA image AN386, Cortex-M4F), as modelled in
 * qemu/hw/arm/mps2.c:
 *   0x00000000 .. 0x003fffff  ZBT SSRAM1 (4 MiB; boot memory, holds the
 *                             vector table: QEMU loads the ELF there)
 *   0x20000000 .. 0x203fffff  ZBT SSRAM 2&3 (4 MiB)
 * On the real board both are RAM; here SSRAM1 plays the part of flash. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
