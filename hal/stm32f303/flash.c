/*
 * Program and erase of the reserved flash pages (stm32f303.ld): the data region (linker symbols
 * __ibb_nv_*: event records and calibration; hal_flash_t ctx NULL) and the device-key page
 * (__ibb_key_*; ctx = stm32_flash_key_region(), used only by the key slot, hal/stm32f303/main.c).
 * Each region is its own hal_flash_t with offsets from its start, so code given one region cannot
 * address the other.
 *
 * STM32F3 flash (RM0316 section 4): 2 KB pages, erased state 0xFF, programmed one 16-bit
 * half-word at a time with CR.PG set; page erase with CR.PER + AR + STRT. The controller is
 * unlocked with the KEY1/KEY2 sequence for each operation and locked again afterwards, so a
 * stray write elsewhere in the program cannot alter flash.
 *
 * While the controller is busy every fetch from flash stalls the CPU. The functions that start
 * an operation and wait for it run from SRAM, and so do the tick and UART interrupt handlers
 * (the vector table is in SRAM too): the receiver's bytes are still caught during an erase.
 * The epoch loop itself is stopped for the whole 20-40 ms of a page erase; it is the caller's
 * job to erase when that is acceptable (not during an event).
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

extern uint32_t __ibb_nv_start[], __ibb_nv_end[];
extern uint32_t __ibb_nv_events_start[], __ibb_nv_events_end[];
extern uint32_t __ibb_nv_calib_start[], __ibb_nv_calib_end[];
extern uint32_t __ibb_key_start[], __ibb_key_end[];

#define PROGRAM_TIMEOUT_US 1000u    /* datasheet: 40-70 us per half-word */
#define ERASE_TIMEOUT_US 100000u    /* datasheet: 20-40 ms per page */

uint32_t stm32_nv_base(void) { return (uint32_t)__ibb_nv_start; }
uint32_t stm32_nv_size(void) { return (uint32_t)__ibb_nv_end - (uint32_t)__ibb_nv_start; }
uint32_t stm32_nv_events_offset(void) { return (uint32_t)__ibb_nv_events_start - (uint32_t)__ibb_nv_start; }
uint32_t stm32_nv_events_size(void) { return (uint32_t)__ibb_nv_events_end - (uint32_t)__ibb_nv_events_start; }
uint32_t stm32_nv_calib_offset(void) { return (uint32_t)__ibb_nv_calib_start - (uint32_t)__ibb_nv_start; }
uint32_t stm32_nv_calib_size(void) { return (uint32_t)__ibb_nv_calib_end - (uint32_t)__ibb_nv_calib_start; }

uint32_t stm32_key_base(void) { return (uint32_t)__ibb_key_start; }
uint32_t stm32_key_size(void) { return (uint32_t)__ibb_key_end - (uint32_t)__ibb_key_start; }

static stm32_flash_region_t s_key_region;

const stm32_flash_region_t *stm32_flash_key_region(void)
{
    s_key_region.base = stm32_key_base();
    s_key_region.size = stm32_key_size();
    return &s_key_region;
}

/* ctx NULL: the data region; else the region it points to. */
static void region_of(const void *ctx, uint32_t *base, uint32_t *size)
{
    const stm32_flash_region_t *r = ctx;
    *base = r != NULL ? r->base : stm32_nv_base();
    *size = r != NULL ? r->size : stm32_nv_size();
}

static bool in_range(const void *ctx, uint32_t offset, size_t len, uint32_t *addr)
{
    uint32_t base, size;
    region_of(ctx, &base, &size);
    *addr = base + offset;
    return offset <= size && len <= (size_t)(size - offset);
}

/* Wait for BSY to clear, bounded; then report and clear the status flags. Runs from SRAM and
 * touches only peripheral registers. */
STM32_RAMFUNC static int flash_wait(uint32_t timeout_us)
{
    const uint32_t start = TIM2->CNT;
    while ((FLASH->SR & FLASH_SR_BSY) != 0u) {
        if ((uint32_t)(TIM2->CNT - start) > timeout_us) {
            return IBB_ETIMEDOUT;
        }
    }
    const uint32_t sr = FLASH->SR;
    FLASH->SR = FLASH_SR_EOP | FLASH_SR_PGERR | FLASH_SR_WRPRTERR; /* write 1 to clear */
    if ((sr & (FLASH_SR_PGERR | FLASH_SR_WRPRTERR)) != 0u) {
        return IBB_EIO;
    }
    return IBB_OK;
}

STM32_RAMFUNC static int flash_program_hw(volatile uint16_t *addr, uint16_t value)
{
    FLASH->CR |= FLASH_CR_PG;
    *addr = value;
    const int rc = flash_wait(PROGRAM_TIMEOUT_US);
    FLASH->CR &= ~FLASH_CR_PG;
    return rc;
}

STM32_RAMFUNC static int flash_erase(uint32_t addr)
{
    FLASH->CR |= FLASH_CR_PER;
    FLASH->AR = addr;
    FLASH->CR |= FLASH_CR_STRT;
    const int rc = flash_wait(ERASE_TIMEOUT_US);
    FLASH->CR &= ~FLASH_CR_PER;
    return rc;
}

static int unlock(void)
{
    if ((FLASH->SR & FLASH_SR_BSY) != 0u) {
        return IBB_EBUSY;
    }
    if ((FLASH->CR & FLASH_CR_LOCK) != 0u) {
        FLASH->KEYR = FLASH_KEY1;
        FLASH->KEYR = FLASH_KEY2;
    }
    if ((FLASH->CR & FLASH_CR_LOCK) != 0u) {
        return IBB_EIO; /* a wrong key sequence locks the controller until the next reset */
    }
    FLASH->SR = FLASH_SR_EOP | FLASH_SR_PGERR | FLASH_SR_WRPRTERR;
    return IBB_OK;
}

static void lock(void)
{
    FLASH->CR |= FLASH_CR_LOCK;
}

int stm32_flash_read(void *ctx, uint32_t offset, uint8_t *buf, size_t len)
{
    uint32_t addr;
    if ((buf == NULL && len > 0u) || !in_range(ctx, offset, len, &addr)) {
        return IBB_EINVAL;
    }
    const volatile uint8_t *src = (const volatile uint8_t *)addr;
    for (size_t i = 0; i < len; i++) {
        buf[i] = src[i];
    }
    return IBB_OK;
}

int stm32_flash_program(void *ctx, uint32_t offset, const uint8_t *buf, size_t len)
{
    uint32_t addr;
    if ((buf == NULL && len > 0u) || !in_range(ctx, offset, len, &addr) || (offset & 1u) != 0u || (len & 1u) != 0u) {
        return IBB_EINVAL;
    }
    volatile uint16_t *dst = (volatile uint16_t *)addr;
    /* Check everything first, so a refused call leaves the flash untouched. */
    for (size_t i = 0; i < len / 2u; i++) {
        const uint16_t v = (uint16_t)(buf[2u * i] | ((uint16_t)buf[2u * i + 1u] << 8));
        if (dst[i] != 0xFFFFu && dst[i] != v) {
            return IBB_EINVAL;
        }
    }
    int rc = unlock();
    if (rc != IBB_OK) {
        return rc;
    }
    for (size_t i = 0; i < len / 2u && rc == IBB_OK; i++) {
        const uint16_t v = (uint16_t)(buf[2u * i] | ((uint16_t)buf[2u * i + 1u] << 8));
        if (dst[i] == v) {
            continue;
        }
        rc = flash_program_hw(&dst[i], v);
        if (rc == IBB_OK && dst[i] != v) {
            rc = IBB_EIO; /* read-back mismatch */
        }
    }
    lock();
    return rc;
}

int stm32_flash_erase_page(void *ctx, uint32_t offset)
{
    uint32_t addr;
    if (offset % FLASH_PAGE_SIZE != 0u || !in_range(ctx, offset, FLASH_PAGE_SIZE, &addr)) {
        return IBB_EINVAL;
    }
    int rc = unlock();
    if (rc != IBB_OK) {
        return rc;
    }
    rc = flash_erase(addr);
    lock();
    if (rc == IBB_OK) {
        const volatile uint32_t *w = (const volatile uint32_t *)addr;
        for (uint32_t i = 0; i < FLASH_PAGE_SIZE / 4u; i++) {
            if (w[i] != 0xFFFFFFFFu) {
                return IBB_EIO;
            }
        }
    }
    return rc;
}
