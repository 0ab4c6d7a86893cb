/*
 * Device key file of a Linux board (hal_linux/linux_key.h).
 */
#define _POSIX_C_SOURCE 200809L
#include "hal_linux/linux_key.h"

#include <errno.h>
#include <fcntl.h>
#include <stdbool.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hal/err.h"

static void wipe(void *p, size_t n)
{
    volatile uint8_t *b = p;
    for (size_t i = 0; i < n; i++) {
        b[i] = 0u;
    }
}

int linux_key_init(linux_key_t *k, const char *path)
{
    if (k == NULL || path == NULL) {
        return IBB_EINVAL;
    }
    const size_t n = strlen(path);
    if (n == 0u || n + 5u > sizeof(k->path)) {
        return IBB_EINVAL;
    }
    memcpy(k->path, path, n + 1u);
    k->sys_errno = 0;
    k->why = NULL;
    return IBB_OK;
}

static int hex_val(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

int linux_key_load(void *ctx, uint8_t key[LINUX_KEY_LEN])
{
    linux_key_t *k = ctx;
    if (k == NULL || key == NULL) {
        return IBB_EINVAL;
    }
    k->sys_errno = 0;
    k->why = NULL;
    const int fd = open(k->path, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd < 0) {
        k->sys_errno = errno;
        return errno == ENOENT ? IBB_ENOENT : IBB_EIO;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        k->sys_errno = errno;
        close(fd);
        return IBB_EIO;
    }
    if (!S_ISREG(st.st_mode) || (st.st_mode & 077) != 0) {
        close(fd);
        k->why = !S_ISREG(st.st_mode) ? "not a regular file" : "readable or writable by group or others (want mode 0600)";
        return IBB_EINVAL;
    }
    char text[2u * LINUX_KEY_LEN + 4u];
    size_t got = 0;
    while (got < sizeof(text)) {
        const ssize_t r = read(fd, text + got, sizeof(text) - got);
        if (r < 0 && errno == EINTR) {
            continue;
        }
        if (r < 0) {
            k->sys_errno = errno;
            close(fd);
            wipe(text, sizeof(text));
            return IBB_EIO;
        }
        if (r == 0) {
            break;
        }
        got += (size_t)r;
    }
    close(fd);
    size_t len = got;
    while (len > 0u && (text[len - 1u] == '\n' || text[len - 1u] == '\r')) {
        len--;
    }
    int rc = len == 2u * LINUX_KEY_LEN ? IBB_OK : IBB_EINVAL;
    for (size_t i = 0; rc == IBB_OK && i < LINUX_KEY_LEN; i++) {
        const int hi = hex_val(text[2u * i]), lo = hex_val(text[2u * i + 1u]);
        if (hi < 0 || lo < 0) {
            rc = IBB_EINVAL;
        } else {
            key[i] = (uint8_t)(hi << 4 | lo);
        }
    }
    wipe(text, sizeof(text));
    if (rc != IBB_OK) {
        wipe(key, LINUX_KEY_LEN);
        k->why = "expected 64 hex digits";
    }
    return rc;
}

static int write_all(int fd, const char *p, size_t n)
{
    while (n > 0u) {
        const ssize_t w = write(fd, p, n);
        if (w < 0 && errno == EINTR) {
            continue;
        }
        if (w <= 0) {
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

static void sync_dir(const char *path)
{
    char dir[LINUX_KEY_PATH_MAX];
    const char *slash = strrchr(path, '/');
    if (slash == NULL) {
        memcpy(dir, ".", 2);
    } else if (slash == path) {
        memcpy(dir, "/", 2);
    } else {
        const size_t n = (size_t)(slash - path);
        memcpy(dir, path, n);
        dir[n] = '\0';
    }
    const int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        (void)fsync(fd);
        close(fd);
    }
}

int linux_key_store(void *ctx, const uint8_t key[LINUX_KEY_LEN])
{
    linux_key_t *k = ctx;
    if (k == NULL || key == NULL) {
        return IBB_EINVAL;
    }
    k->sys_errno = 0;
    k->why = NULL;
    bool all00 = true, allff = true;
    for (size_t i = 0; i < LINUX_KEY_LEN; i++) {
        all00 = all00 && key[i] == 0x00u;
        allff = allff && key[i] == 0xFFu;
    }
    if (all00 || allff) {
        return IBB_EINVAL;
    }
    struct stat st;
    if (lstat(k->path, &st) == 0) {
        return IBB_EBUSY;
    }
    char tmp[LINUX_KEY_PATH_MAX];
    const size_t plen = strnlen(k->path, sizeof(k->path) - 5u); /* init kept room for ".tmp" */
    memcpy(tmp, k->path, plen);
    memcpy(tmp + plen, ".tmp", 5);
    (void)unlink(tmp); /* left by a cut store: never linked to PATH, so not a key */
    const int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd < 0) {
        k->sys_errno = errno;
        return IBB_EIO;
    }
    static const char k_hex[] = "0123456789abcdef";
    char text[2u * LINUX_KEY_LEN + 1u];
    for (size_t i = 0; i < LINUX_KEY_LEN; i++) {
        text[2u * i] = k_hex[key[i] >> 4];
        text[2u * i + 1u] = k_hex[key[i] & 0xFu];
    }
    text[2u * LINUX_KEY_LEN] = '\n';
    int rc = IBB_OK;
    /* fchmod: the umask may have taken bits away, never add any; make it exactly 0600 */
    if (fchmod(fd, 0600) != 0 || write_all(fd, text, sizeof(text)) != 0 || fsync(fd) != 0) {
        k->sys_errno = errno;
        rc = IBB_EIO;
    }
    wipe(text, sizeof(text));
    if (close(fd) != 0 && rc == IBB_OK) {
        k->sys_errno = errno;
        rc = IBB_EIO;
    }
    if (rc == IBB_OK && link(tmp, k->path) != 0) {
        k->sys_errno = errno;
        rc = errno == EEXIST ? IBB_EBUSY : IBB_EIO;
    }
    (void)unlink(tmp);
    if (rc == IBB_OK) {
        sync_dir(k->path);
    }
    return rc;
}
