/*
 * One error convention for the whole project: functions return int, 0 (or a count) on success,
 * a negative IBB_E* value on failure. The values are fixed here rather than taken from <errno.h>
 * because newlib and glibc disagree on some (ETIMEDOUT is 116 in newlib, 110 in glibc) and these
 * codes are written into logs and records that are read on another machine.
 */
#ifndef IBB_HAL_ERR_H
#define IBB_HAL_ERR_H

#ifdef __cplusplus
extern "C" {
#endif

enum ibb_err {
    IBB_OK = 0,
    IBB_EIO = -1,        /* bus transfer failed (NACK, framing) */
    IBB_ETIMEDOUT = -2,  /* bus or device did not answer in time (stuck bus, silent receiver) */
    IBB_ENODEV = -3,     /* identity register did not match */
    IBB_EINVAL = -4,     /* bad argument or configuration */
    IBB_EAGAIN = -5,     /* no data yet, try next epoch */
    IBB_ESTALE = -6,     /* data did not update (frozen sensor) */
    IBB_EBADMSG = -7,    /* checksum / CRC / framing error in a message */
    IBB_ENOSPC = -8,     /* buffer or storage full */
    IBB_ERANGE = -9,     /* value out of representable range */
    IBB_ENOTSUP = -10,   /* feature not supported by this part or board */
    IBB_ENOENT = -11,    /* nothing stored / not found */
    IBB_EBUSY = -12,     /* operation in progress */
    IBB_ENAK = -13       /* receiver answered ACK-NAK */
};

/* Short stable name of an error code ("EIO", ...); "E?" for unknown values. */
const char *ibb_strerror(int err);

#ifdef __cplusplus
}
#endif
#endif /* IBB_HAL_ERR_H */
