/*
 * Exception and interrupt handler names of this board (the vector table is in startup.c).
 * Handlers that other files define strongly are declared here so each definition has a prototype.
 */
#ifndef IBB_STM32F303_IRQ_H
#define IBB_STM32F303_IRQ_H

void Reset_Handler(void);
void NMI_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
void SVC_Handler(void);
void DebugMon_Handler(void);
void PendSV_Handler(void);
void SysTick_Handler(void);
void TIM2_IRQHandler(void);
void USART1_IRQHandler(void);
void USART2_IRQHandler(void);

#endif
