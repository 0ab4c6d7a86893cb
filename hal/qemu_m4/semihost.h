/*
 * ARM semihosting (the "Semihosting for AArch32 and AArch64" specification, v2): on M-profile the
 * call is BKPT 0xAB with the operation in r0 and a parameter block in r1. QEMU implements it with
 * -semihosting-config enable=on,target=native; files are opened relative to QEMU's working directory.
 * Every function returns a negative IBB_E* code on failure.
 */
#ifndef IBB_QEMU_SEMIHOST_H
#define IBB_QEMU_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

enum sh_mode {               /* SYS_OPEN modes: the fopen() strings in this order */
    SH_MODE_R = 0, SH_MODE_RB = 1, SH_MODE_W = 4, SH_MODE_WB = 5, SH_MODE_A = 8, SH_MODE_AB = 9
};

/* Returns a handle (>= 0) or a negative error. ":tt" opens the console (R: stdin, W: stdout, A: stderr). */
int sh_open(const char *path, enum sh_mode mode);
int sh_close(int handle);
/* Bytes written / read (0 at end of file for read), or a negative error. */
int sh_write(int handle, const void *buf, size_t len);
int sh_read(int handle, void *buf, size_t len);
int sh_seek(int handle, uint32_t pos);
/* File length in bytes, or a negative error. */
long sh_flen(int handle);
int sh_remove(const char *path);
int sh_rename(const char *from, const char *to);
/* The command line QEMU was given with -semihosting-config arg=...,arg=... (space separated). */
int sh_get_cmdline(char *buf, size_t cap);
/* Text to the debug console (stderr of QEMU). */
void sh_write0(const char *s);
/* SYS_EXIT_EXTENDED with ADP_Stopped_ApplicationExit: QEMU exits with status `code`. */
__attribute__((noreturn)) void sh_exit(int code);

#endif
