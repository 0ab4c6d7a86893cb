/* File-backed (or RAM) emulation of the board's flash (see linux_flash.h). */
#define _GNU_SOURCE /* flock(), sync_file_range() */

#include "hal_linux/linux_flash.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#define CHUNK 256u /* bytes per read-modify-write step (stack buffer, no heap) */

static int geometry_ok(uint32_t size, uint32_t page_size)
{
    return page_size >= 2u && (page_size % 2u) == 0u && size > 0u && (size % page_size) == 0u;
}

/* offset + len inside [0, size), without overflow. */
static int in_range(const linux_flash_t *f, uint32_t offset, size_t len)
{
    return offset <= f->size && len <= (size_t)(f->size - offset);
}

static int pread_all(int fd, uint8_t *buf, size_t len, off_t off)
{
    while (len > 0) {
        ssize_t n = pread(fd, buf, len, off);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n < 0) {
            return -errno;
        }
        if (n == 0) {
            return -EIO; /* file shorter than it should be (truncated behind our back) */
        }
        buf += n;
        len -= (size_t)n;
        off += n;
    }
    return 0;
}

static int pwrite_all(int fd, const uint8_t *buf, size_t len, off_t off)
{
    while (len > 0) {
        ssize_t n = pwrite(fd, buf, len, off);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n < 0) {
            return -errno;
        }
        buf += n;
        len -= (size_t)n;
        off += n;
    }
    return 0;
}

static int sys_fail(linux_flash_t *f, int neg_errno)
{
    f->sys_errno = -neg_errno;
    return f->sys_errno == ENOSPC ? IBB_ENOSPC : IBB_EIO;
}

/* Fill [off, off+len) of the file with 0xFF. */
static int fill_erased(linux_flash_t *f, uint32_t off, uint32_t len)
{
    uint8_t ff[CHUNK];
    memset(ff, 0xFF, sizeof ff);
    while (len > 0) {
        uint32_t n = len < CHUNK ? len : CHUNK;
        int rc = pwrite_all(f->fd, ff, n, (off_t)off);
        if (rc != 0) {
            return sys_fail(f, rc);
        }
        off += n;
        len -= n;
    }
    return 0;
}

static int sync_file(linux_flash_t *f)
{
    if (fsync(f->fd) != 0) {
        f->sys_errno = errno;
        return IBB_EIO;
    }
    return 0;
}

/* After a program or erase of [off, off+len): wait for the disk, or only start the write-back. */
static int sync_range(linux_flash_t *f, uint32_t off, size_t len)
{
    if (f->sync_each) {
        return sync_file(f);
    }
    if (sync_file_range(f->fd, (off_t)off, (off_t)len, SYNC_FILE_RANGE_WRITE) != 0) {
        f->sys_errno = errno;
        return IBB_EIO;
    }
    return 0;
}

static void reset(linux_flash_t *f)
{
    f->fd = -1;
    f->ram = NULL;
    f->size = 0;
    f->page_size = 0;
    f->sys_errno = 0;
    f->created = 0;
    f->sync_each = 1;
}

int linux_flash_open(linux_flash_t *f, const char *path, uint32_t size, uint32_t page_size)
{
    reset(f);
    if (path == NULL || !geometry_ok(size, page_size)) {
        return IBB_EINVAL;
    }
    int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
        f->sys_errno = errno;
        return IBB_EIO;
    }
    f->fd = fd;
    f->size = size;
    f->page_size = page_size;
    int rc = 0;
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
        f->sys_errno = errno;
        rc = (errno == EWOULDBLOCK) ? IBB_EBUSY : IBB_EIO;
        goto fail;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        f->sys_errno = errno;
        rc = IBB_EIO;
        goto fail;
    }
    if (!S_ISREG(st.st_mode)) {
        f->sys_errno = EINVAL;
        rc = IBB_EINVAL;
        goto fail;
    }
    if (st.st_size == 0) {
        rc = fill_erased(f, 0, size);
        if (rc == 0) {
            rc = sync_file(f);
        }
        if (rc != 0) {
            goto fail;
        }
        f->created = 1;
    } else if (st.st_size != (off_t)size) {
        /* Not a store of this geometry: refuse rather than resize someone's file. */
        f->sys_errno = 0;
        rc = IBB_EINVAL;
        goto fail;
    }
    return 0;
fail:;
    int e = f->sys_errno;
    linux_flash_close(f);
    f->sys_errno = e;
    return rc;
}

int linux_flash_open_ram(linux_flash_t *f, uint8_t *ram, uint32_t size, uint32_t page_size)
{
    reset(f);
    if (ram == NULL || !geometry_ok(size, page_size)) {
        return IBB_EINVAL;
    }
    memset(ram, 0xFF, size);
    f->ram = ram;
    f->size = size;
    f->page_size = page_size;
    return 0;
}

void linux_flash_set_sync(linux_flash_t *f, int each)
{
    f->sync_each = each ? 1 : 0;
}

void linux_flash_close(linux_flash_t *f)
{
    if (f->fd >= 0) {
        (void)fsync(f->fd);  /* whatever async write-back has not finished */
        (void)close(f->fd); /* also drops the flock */
    }
    reset(f);
}

static int usable(const linux_flash_t *f)
{
    return f != NULL && (f->fd >= 0 || f->ram != NULL);
}

int linux_flash_read(void *ctx, uint32_t offset, uint8_t *buf, size_t len)
{
    linux_flash_t *f = ctx;
    if (!usable(f) || (buf == NULL && len > 0) || !in_range(f, offset, len)) {
        return IBB_EINVAL;
    }
    if (len == 0) {
        return 0;
    }
    if (f->ram != NULL) {
        memcpy(buf, f->ram + offset, len);
        return 0;
    }
    int rc = pread_all(f->fd, buf, len, (off_t)offset);
    return rc != 0 ? sys_fail(f, rc) : 0;
}

int linux_flash_program(void *ctx, uint32_t offset, const uint8_t *buf, size_t len)
{
    linux_flash_t *f = ctx;
    if (!usable(f) || (buf == NULL && len > 0) || !in_range(f, offset, len) ||
        (offset % 2u) != 0u || (len % 2u) != 0u) {
        return IBB_EINVAL;
    }
    if (len == 0) {
        return 0;
    }
    if (f->ram != NULL) {
        for (size_t i = 0; i < len; i++) {
            f->ram[offset + i] &= buf[i]; /* programming only clears bits */
        }
        return 0;
    }
    uint8_t cur[CHUNK];
    size_t done = 0;
    while (done < len) {
        size_t n = len - done < CHUNK ? len - done : CHUNK;
        off_t off = (off_t)offset + (off_t)done;
        int rc = pread_all(f->fd, cur, n, off);
        if (rc != 0) {
            return sys_fail(f, rc);
        }
        for (size_t i = 0; i < n; i++) {
            cur[i] &= buf[done + i];
        }
        rc = pwrite_all(f->fd, cur, n, off);
        if (rc != 0) {
            return sys_fail(f, rc);
        }
        done += n;
    }
    return sync_range(f, offset, len);
}

int linux_flash_erase_page(void *ctx, uint32_t offset)
{
    linux_flash_t *f = ctx;
    if (!usable(f) || offset >= f->size) {
        return IBB_EINVAL;
    }
    uint32_t page = offset - (offset % f->page_size);
    if (f->ram != NULL) {
        memset(f->ram + page, 0xFF, f->page_size);
        return 0;
    }
    int rc = fill_erased(f, page, f->page_size);
    return rc != 0 ? rc : sync_range(f, page, f->page_size);
}

void linux_flash_bind(linux_flash_t *f, hal_flash_t *hal)
{
    hal->read = linux_flash_read;
    hal->program = linux_flash_program;
    hal->erase_page = linux_flash_erase_page;
    hal->page_size = f->page_size;
    hal->size = f->size;
    hal->ctx = f;
}
