/* The Cortex-M3 semihosting runner's start-up for QEMU's mps2-an385 board (Cortex-M3): the
 * vector table QEMU boots from (initial stack pointer, reset vector) and a fault handler. The
 * reset vector enters newlib's rdimon start-up (_start: .bss, argv from the semihosting command
 * line, constructors, main, exit), whose stdio runs over ARM semihosting: QEMU performs the
 * program's fopen / fread / fwrite / exit on the host (-semihosting-config target=native).
 * Nothing here is Due code; tests/rig/test_cortex_m3.py runs the core's model evaluation this
 * way and compares its answers with the native build's bit for bit. */
#include <stdint.h>

extern uint32_t __stack_top[];
extern void _start(void);

/* Any fault ends the run with exit status 99 (SYS_EXIT_EXTENDED), so the test sees it at once. */
__attribute__((noreturn)) static void fault(void) {
  static const uint32_t block[2] = {0x20026u /* ADP_Stopped_ApplicationExit */, 99u};
  register uint32_t r0 __asm__("r0") = 0x20u; /* SYS_EXIT_EXTENDED */
  register const uint32_t* r1 __asm__("r1") = block;
  __asm__ volatile("bkpt 0xab" : : "r"(r0), "r"(r1) : "memory");
  for (;;) {
  }
}

__attribute__((section(".vectors"), used)) static const void* const vectors[16] = {
    __stack_top, (const void*)_start, (const void*)fault, (const void*)fault,
    (const void*)fault, (const void*)fault, (const void*)fault, 0, 0, 0, 0,
    (const void*)fault, (const void*)fault, 0, (const void*)fault, (const void*)fault,
};
