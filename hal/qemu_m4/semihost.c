/* ARM semihosting calls (see semihost.h). Operation numbers from the semihosting specification. */
#include "semihost.h"

#include <string.h>

#include "hal/err.h"

enum {
    SYS_OPEN = 0x01, SYS_CLOSE = 0x02, SYS_WRITE0 = 0x04, SYS_WRITE = 0x05, SYS_READ = 0x06,
    SYS_SEEK = 0x0A, SYS_FLEN = 0x0C, SYS_REMOVE = 0x0E, SYS_RENAME = 0x0F, SYS_GET_CMDLINE = 0x15,
    SYS_EXIT_EXTENDED = 0x20
};
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static int sh_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int)r0;
}

int sh_open(const char *path, enum sh_mode mode)
{
    const uint32_t blk[3] = {(uint32_t)path, (uint32_t)mode, (uint32_t)strlen(path)};
    int h = sh_call(SYS_OPEN, blk);
    return h < 0 ? IBB_EIO : h;
}

int sh_close(int handle)
{
    const uint32_t blk[1] = {(uint32_t)handle};
    return sh_call(SYS_CLOSE, blk) == 0 ? IBB_OK : IBB_EIO;
}

int sh_write(int handle, const void *buf, size_t len)
{
    const uint32_t blk[3] = {(uint32_t)handle, (uint32_t)buf, (uint32_t)len};
    int left = sh_call(SYS_WRITE, blk); /* bytes NOT written */
    if (left < 0 || (size_t)left > len) {
        return IBB_EIO;
    }
    return (int)(len - (size_t)left);
}

int sh_read(int handle, void *buf, size_t len)
{
    const uint32_t blk[3] = {(uint32_t)handle, (uint32_t)buf, (uint32_t)len};
    int left = sh_call(SYS_READ, blk); /* bytes NOT read; len at end of file */
    if (left < 0 || (size_t)left > len) {
        return IBB_EIO;
    }
    return (int)(len - (size_t)left);
}

int sh_seek(int handle, uint32_t pos)
{
    const uint32_t blk[2] = {(uint32_t)handle, pos};
    return sh_call(SYS_SEEK, blk) == 0 ? IBB_OK : IBB_EIO;
}

long sh_flen(int handle)
{
    const uint32_t blk[1] = {(uint32_t)handle};
    int n = sh_call(SYS_FLEN, blk);
    return n < 0 ? IBB_EIO : (long)n;
}

int sh_remove(const char *path)
{
    const uint32_t blk[2] = {(uint32_t)path, (uint32_t)strlen(path)};
    return sh_call(SYS_REMOVE, blk) == 0 ? IBB_OK : IBB_EIO;
}

int sh_rename(const char *from, const char *to)
{
    const uint32_t blk[4] = {(uint32_t)from, (uint32_t)strlen(from), (uint32_t)to, (uint32_t)strlen(to)};
    return sh_call(SYS_RENAME, blk) == 0 ? IBB_OK : IBB_EIO;
}

int sh_get_cmdline(char *buf, size_t cap)
{
    uint32_t blk[2] = {(uint32_t)buf, (uint32_t)cap};
    if (cap == 0 || sh_call(SYS_GET_CMDLINE, blk) != 0) {
        return IBB_EIO;
    }
    buf[blk[1] < cap ? blk[1] : cap - 1u] = '\0';
    return (int)blk[1];
}

void sh_write0(const char *s)
{
    (void)sh_call(SYS_WRITE0, s);
}

void sh_exit(int code)
{
    const uint32_t blk[2] = {ADP_STOPPED_APPLICATION_EXIT, (uint32_t)code};
    (void)sh_call(SYS_EXIT_EXTENDED, blk);
    for (;;) {
    }
}
