/*
 * Minimal bare-metal start-up for a Cortex-M4F (QEMU mps2-an386): the vector table and a
 * reset handler that enables the FPU and hands over to newlib's crt0 (_start), which
 * zeroes .bss, sets up semihosting and calls main.
 */
#include <stdint.h>

extern uint32_t __stack_top;
extern void _start(void);
void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void) {
    SCB_CPACR |= (0xFu << 20);            /* CP10, CP11: full access to the FPU */
    __asm volatile("dsb\n isb");
    _start();
    for (;;) {}
}

void Default_Handler(void) { for (;;) {} }

__attribute__((section(".isr_vector"), used))
static void (*const vector_table[16])(void) = {
    (void (*)(void))(&__stack_top), Reset_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0, Default_Handler,
    SysTick_Handler,
};
