/*
 * The device key of a Linux board: a file at a configured path (ibb-linux --key-file), written
 * once, mode 0600. The same format as `ibb-sim --key-file` and `tools/ibb-verify --key-file`: the
 * 32-byte key as 64 hex digits and a newline.
 *
 * Write-once and power-cut safe: the key is written to PATH.tmp (created exclusively, mode 0600),
 * flushed (fsync), then linked to PATH with link(2), which fails when PATH exists (no replacement,
 * even by a second process racing this one), and the directory is flushed. A power cut leaves no
 * PATH (PATH.tmp, never read as a key, is removed by the next store) or the complete file.
 * Loading refuses a file that group or others may read or write (IBB_EINVAL): a key that others
 * could read is not treated as the device key.
 * Portable part of hal/linux: libc only.
 */
#ifndef IBB_HAL_LINUX_KEY_H
#define IBB_HAL_LINUX_KEY_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define LINUX_KEY_LEN 32u
#define LINUX_KEY_PATH_MAX 256u

typedef struct linux_key {
    char path[LINUX_KEY_PATH_MAX];
    int sys_errno;     /* errno of the last failing system call, for messages; 0 otherwise */
    const char *why;   /* short reason of the last IBB_EINVAL from load ("mode", "format"), or NULL */
} linux_key_t;

/* IBB_EINVAL when path is NULL, empty or longer than LINUX_KEY_PATH_MAX - 5 (room for ".tmp"). */
int linux_key_init(linux_key_t *k, const char *path);
/* Hook-shaped (console_hooks_t.key_load / key_store, ctx = the linux_key_t).
 * load: IBB_OK with the key; IBB_ENOENT when the file does not exist; IBB_EINVAL for a bad mode or
 * content (why says which); IBB_EIO for a read failure (sys_errno).
 * store: IBB_EBUSY when PATH exists; IBB_EINVAL for an all-0x00 / all-0xFF key; IBB_EIO (sys_errno)
 * when a system call fails, PATH then not existing. */
int linux_key_load(void *ctx, uint8_t key[LINUX_KEY_LEN]);
int linux_key_store(void *ctx, const uint8_t key[LINUX_KEY_LEN]);

#ifdef __cplusplus
}
#endif
#endif
