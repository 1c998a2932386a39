/* STM32F405/407 peripheral registers the port uses (RM0090 rev 19): RCC, FLASH, PWR, GPIO.
 * bxCAN and the IWDG have their own register blocks in bxcan.h and iwdg.h. */
#ifndef FLEXARM_STM32F4_H
#define FLEXARM_STM32F4_H

#include <stdint.h>

#include "cm4.h"

#define RCC_BASE   0x40023800u
#define RCC_CR       CM4_REG(RCC_BASE + 0x00u)
#define RCC_PLLCFGR  CM4_REG(RCC_BASE + 0x04u)
#define RCC_CFGR     CM4_REG(RCC_BASE + 0x08u)
#define RCC_AHB1ENR  CM4_REG(RCC_BASE + 0x30u)
#define RCC_APB1ENR  CM4_REG(RCC_BASE + 0x40u)
#define RCC_CSR      CM4_REG(RCC_BASE + 0x74u)

#define RCC_CR_HSEON   (1u << 16)
#define RCC_CR_HSERDY  (1u << 17)
#define RCC_CR_PLLON   (1u << 24)
#define RCC_CR_PLLRDY  (1u << 25)
#define RCC_PLLCFGR_SRC_HSE (1u << 22)
#define RCC_CFGR_SW_PLL  2u
#define RCC_CFGR_SWS_PLL (2u << 2)
#define RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define RCC_AHB1ENR_GPIOBEN (1u << 1)
#define RCC_APB1ENR_CAN1EN  (1u << 25)
#define RCC_APB1ENR_PWREN   (1u << 28)
#define RCC_CSR_RMVF        (1u << 24)  /* remove the reset flags */
#define RCC_CSR_IWDGRSTF    (1u << 29)  /* the last reset came from the IWDG */

#define FLASH_ACR    CM4_REG(0x40023C00u)
#define FLASH_ACR_LATENCY_5WS 5u
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN   (1u << 9)
#define FLASH_ACR_DCEN   (1u << 10)

#define PWR_CR       CM4_REG(0x40007000u)
#define PWR_CR_VOS   (1u << 14)

#define GPIOB_BASE   0x40020400u
#define GPIOB_MODER   CM4_REG(GPIOB_BASE + 0x00u)
#define GPIOB_OSPEEDR CM4_REG(GPIOB_BASE + 0x08u)
#define GPIOB_PUPDR   CM4_REG(GPIOB_BASE + 0x0Cu)
#define GPIOB_AFRH    CM4_REG(GPIOB_BASE + 0x24u)

#define IRQ_CAN1_RX0 20u

#endif
