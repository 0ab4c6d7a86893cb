/*
 * Flash emulated by a file on a Linux board: a fixed-size file that erases to 0xFF in pages and
 * programs with NOR semantics (new = old AND data, in 16-bit half-words as on the STM32F3).
 *
 * Durability, two modes:
 *  - sync each (the default after open): every program and erase ends with fsync(), so what was
 *    reported written survives a power cut as in real flash. That costs a disk flush per call:
 *    measured on an ext4 virtual disk, 1000 programs of 32 bytes 5 ms apart took 2.0 ms mean and
 *    17 ms max each (0.13 ms / 4.3 ms in async mode), and the record store programs once per
 *    epoch while it writes a record, so this mode makes the 5 ms epochs late;
 *  - async (linux_flash_set_sync(f, 0)): the bytes go to the page cache and the kernel is asked to
 *    start writing them back at once (sync_file_range SYNC_FILE_RANGE_WRITE, which does not wait);
 *    the power-cut window is the device's write time instead of the page-cache expiry (30 s by
 *    default). close() does a full fsync.
 *
 * A RAM variant (caller's buffer, same rules) serves runs without a store file.
 * Portable part of hal/linux: libc only.
 */
#ifndef IBB_HAL_LINUX_FLASH_H
#define IBB_HAL_LINUX_FLASH_H

#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LINUX_FLASH_DEFAULT_SIZE (64u * 1024u)  /* as the host board: 32 pages of 2 KiB */
#define LINUX_FLASH_DEFAULT_PAGE 2048u

typedef struct linux_flash {
    int fd;            /* -1 for the RAM variant or when closed */
    uint8_t *ram;      /* RAM variant's storage, NULL for a file */
    uint32_t size;
    uint32_t page_size;
    int sys_errno;     /* errno of the last failing system call, for messages */
    int created;       /* 1 when open() created (and erased) the file */
    int sync_each;     /* 1: fsync after every program/erase; 0: start write-back, do not wait */
} linux_flash_t;

/* Open or create path. A new (empty) file is filled with 0xFF to size bytes; an existing file must
 * have exactly size bytes (IBB_EINVAL otherwise: it is not left changed). The file is locked
 * (flock, exclusive) so a second process gets IBB_EBUSY. size must be a non-zero multiple of
 * page_size, page_size even. Returns 0 or a negative IBB_E* (sys_errno set for system failures). */
int linux_flash_open(linux_flash_t *f, const char *path, uint32_t size, uint32_t page_size);
/* Use ram[size] as the flash (erased to 0xFF here). Same geometry rules. */
int linux_flash_open_ram(linux_flash_t *f, uint8_t *ram, uint32_t size, uint32_t page_size);
/* Choose the durability mode (see above). No effect on the RAM variant. */
void linux_flash_set_sync(linux_flash_t *f, int each);
/* fsync()s a file store, closes it. */
void linux_flash_close(linux_flash_t *f);

void linux_flash_bind(linux_flash_t *f, hal_flash_t *hal);

/* The hal_flash_t operations (ctx is a linux_flash_t *).
 * read: any offset/length inside the flash.
 * program: offset and len even (half-words), inside the flash; result is old AND data.
 * erase_page: the page containing offset is set to 0xFF (as the STM32 erases the page of FLASH_AR). */
int linux_flash_read(void *ctx, uint32_t offset, uint8_t *buf, size_t len);
int linux_flash_program(void *ctx, uint32_t offset, const uint8_t *buf, size_t len);
int linux_flash_erase_page(void *ctx, uint32_t offset);

#ifdef __cplusplus
}
#endif
#endif
