/*
 * newlib system calls of the QEMU image, on semihosting: the runner (main.c) writes its output files
 * with stdio (host_sim/writers.c, the same writers as ibb-sim) and newlib needs these underneath.
 * File descriptors 0..2 are the semihosting console; others map to semihosting handles.
 * Only the runner uses them: the firmware libraries do no I/O and no allocation.
 */
#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#include "semihost.h"

#define MAX_FDS 16

int _open(const char *path, int flags, int mode);
int _close(int fd);
int _read(int fd, char *buf, int len);
int _write(int fd, const char *buf, int len);
int _lseek(int fd, int off, int whence);
int _fstat(int fd, struct stat *st);
int _isatty(int fd);
void *_sbrk(ptrdiff_t incr);
int _link(const char *from, const char *to);
int _unlink(const char *path);
int _kill(int pid, int sig);
int _getpid(void);
void _exit(int code);

static int s_handle[MAX_FDS];    /* semihosting handle + 1 (0 = slot free) */
static uint32_t s_pos[MAX_FDS];  /* position, for lseek(SEEK_CUR/SEEK_END) */

static int console_handle(int fd)
{
    static const enum sh_mode k_mode[3] = {SH_MODE_R, SH_MODE_W, SH_MODE_A};
    if (s_handle[fd] == 0) {
        int h = sh_open(":tt", k_mode[fd]);
        if (h < 0) {
            return -1;
        }
        s_handle[fd] = h + 1;
    }
    return s_handle[fd] - 1;
}

static int handle_of(int fd)
{
    if (fd < 0 || fd >= MAX_FDS) {
        return -1;
    }
    if (fd < 3) {
        return console_handle(fd);
    }
    return s_handle[fd] - 1;
}

int _open(const char *path, int flags, int mode)
{
    (void)mode;
    enum sh_mode m = SH_MODE_RB;
    const int acc = flags & O_ACCMODE;
    if (acc != O_RDONLY) {
        m = (flags & O_APPEND) ? SH_MODE_AB : SH_MODE_WB;
    }
    int fd = 3;
    while (fd < MAX_FDS && s_handle[fd] != 0) {
        fd++;
    }
    if (fd == MAX_FDS) {
        errno = EMFILE;
        return -1;
    }
    int h = sh_open(path, m);
    if (h < 0) {
        errno = ENOENT;
        return -1;
    }
    s_handle[fd] = h + 1;
    s_pos[fd] = 0;
    return fd;
}

int _close(int fd)
{
    if (fd < 3 || fd >= MAX_FDS || s_handle[fd] == 0) {
        return fd >= 0 && fd < 3 ? 0 : (errno = EBADF, -1);
    }
    int rc = sh_close(s_handle[fd] - 1);
    s_handle[fd] = 0;
    return rc < 0 ? (errno = EIO, -1) : 0;
}

int _read(int fd, char *buf, int len)
{
    int h = handle_of(fd);
    if (h < 0 || len < 0) {
        errno = EBADF;
        return -1;
    }
    int n = sh_read(h, buf, (size_t)len);
    if (n < 0) {
        errno = EIO;
        return -1;
    }
    s_pos[fd] += (uint32_t)n;
    return n;
}

int _write(int fd, const char *buf, int len)
{
    int h = handle_of(fd);
    if (h < 0 || len < 0) {
        errno = EBADF;
        return -1;
    }
    int n = sh_write(h, buf, (size_t)len);
    if (n < 0) {
        errno = EIO;
        return -1;
    }
    s_pos[fd] += (uint32_t)n;
    return n;
}

int _lseek(int fd, int off, int whence)
{
    int h = handle_of(fd);
    if (h < 0 || fd < 3) {
        errno = fd < 3 ? ESPIPE : EBADF;
        return -1;
    }
    long base = 0;
    if (whence == SEEK_CUR) {
        base = (long)s_pos[fd];
    } else if (whence == SEEK_END) {
        base = sh_flen(h);
        if (base < 0) {
            errno = EIO;
            return -1;
        }
    }
    const long pos = base + off;
    if (pos < 0 || sh_seek(h, (uint32_t)pos) < 0) {
        errno = EINVAL;
        return -1;
    }
    s_pos[fd] = (uint32_t)pos;
    return (int)pos;
}

int _fstat(int fd, struct stat *st)
{
    memset(st, 0, sizeof(*st));
    st->st_mode = fd < 3 ? S_IFCHR : S_IFREG;
    return 0;
}

int _isatty(int fd)
{
    return fd >= 0 && fd < 3;
}

extern char __heap_start[], __heap_end[];

void *_sbrk(ptrdiff_t incr)
{
    static char *brk = __heap_start;
    if (incr < 0 || (size_t)incr > (size_t)(__heap_end - brk)) {
        errno = ENOMEM;
        return (void *)-1;
    }
    char *old = brk;
    brk += incr;
    return old;
}

/* newlib's rename() is link() + unlink(old): link does the semihosting rename, and the unlink of
 * the name that no longer exists then succeeds. */
int _link(const char *from, const char *to)
{
    return sh_rename(from, to) == 0 ? 0 : (errno = EIO, -1);
}

int _unlink(const char *path)
{
    int h = sh_open(path, SH_MODE_RB);
    if (h < 0) {
        return 0; /* gone already (see _link) */
    }
    (void)sh_close(h);
    return sh_remove(path) == 0 ? 0 : (errno = EIO, -1);
}

int _kill(int pid, int sig)
{
    (void)pid;
    (void)sig;
    errno = EINVAL;
    return -1;
}

int _getpid(void)
{
    return 1;
}

void _exit(int code)
{
    sh_exit(code);
}
