/* Start-up of the conformance program on the Arm MPS2 AN386 board (Cortex-M4F), as emulated by
 * qemu-system-arm -M mps2-an386. Reset: copy .data from flash, zero .bss, grant the FPU
 * (CP10/CP11), open the semihosting handles, run the C++ constructors, then main; its return
 * value is the emulator's exit code (semihosting SYS_EXIT); no arguments. */
#include <stdint.h>

extern uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end;
extern uint32_t __stack_top;
extern void __libc_init_array(void);
#ifndef DSERVO_M4_NO_SEMIHOSTING
extern void initialise_monitor_handles(void);
#endif
extern void exit(int status) __attribute__((noreturn));
extern int main(int argc, char** argv);

void reset_entry(void) __attribute__((noreturn));
void fault_entry(void);

/* The program tells the emulator how it failed: a fault ends the run with status 3. */
void fault_entry(void) {
  exit(3);
}

void reset_entry(void) {
  const uint32_t* src = &__data_load;
  for (uint32_t* dst = &__data_start; dst < &__data_end; ++dst) *dst = *src++;
  for (uint32_t* dst = &__bss_start; dst < &__bss_end; ++dst) *dst = 0;
  volatile uint32_t* const cpacr = (volatile uint32_t*)0xE000ED88u;
  *cpacr |= 0xFu << 20;
  __asm__ volatile("dsb\n\tisb" ::: "memory");
#ifndef DSERVO_M4_NO_SEMIHOSTING
  initialise_monitor_handles();
#endif
  __libc_init_array();
  exit(main(0, 0));
}

/* Armv7-M vector table: initial stack pointer, reset, then the fault and system handlers. */
typedef void (*vector_fn)(void);
__attribute__((section(".vectors"), used)) const vector_fn vector_table[16] = {
    (vector_fn)(uintptr_t)&__stack_top,
    reset_entry,
    fault_entry, /* NMI */
    fault_entry, /* HardFault */
    fault_entry, /* MemManage */
    fault_entry, /* BusFault */
    fault_entry, /* UsageFault */
    0, 0, 0, 0,
    fault_entry, /* SVCall */
    fault_entry, /* DebugMonitor */
    0,
    fault_entry, /* PendSV */
    fault_entry, /* SysTick */
};

/* newlib's __libc_init_array calls these; there is nothing to do before or after. */
void _init(void) {}
void _fini(void) {}
