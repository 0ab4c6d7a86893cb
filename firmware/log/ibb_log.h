/*
 * The native log (docs/log-format.md): framing, CRC-32, encoding and decoding of records.
 * Pure functions over byte buffers, no I/O and no heap, so the firmware (streaming a raw log),
 * ibb-sim and the QEMU build share this one implementation.
 */
#ifndef IBB_LOG_H
#define IBB_LOG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define IBB_LOG_MAGIC "IBBLOG\r\n"
#define IBB_LOG_MAGIC_LEN 8u
#define IBB_LOG_FILE_HDR_LEN 12u
#define IBB_LOG_VERSION 1u
#define IBB_LOG_SYNC0 0xA5u
#define IBB_LOG_SYNC1 0x5Au
#define IBB_LOG_FRAME_OVERHEAD 9u
#define IBB_LOG_MAX_PAYLOAD 4096u
#define IBB_LOG_UART_MAX 4088u

enum ibb_log_type { IBB_REC_HEADER = 1, IBB_REC_IMU = 2, IBB_REC_UART = 3, IBB_REC_NOTE = 4 };

#define IBB_LOG_HEADER_LEN 196u
#define IBB_LOG_IMU_LEN 34u

/* IMU record flags */
#define IBB_IMU_ACCEL_NEW 0x0001u
#define IBB_IMU_GYRO_NEW 0x0002u
#define IBB_IMU_MAG_NEW 0x0004u
#define IBB_IMU_TEMP_VALID 0x0008u
#define IBB_IMU_ACCEL_CLIP 0x0010u
#define IBB_IMU_GYRO_CLIP 0x0020u
#define IBB_IMU_MAG_CLIP 0x0040u
#define IBB_IMU_ACCEL_ERR 0x0080u
#define IBB_IMU_GYRO_ERR 0x0100u
#define IBB_IMU_MAG_ERR 0x0200u

/* Header flags */
#define IBB_HDR_MAG_PRESENT 0x01u
#define IBB_HDR_TEMP_PRESENT 0x02u
#define IBB_HDR_GNSS_PRESENT 0x04u

typedef struct ibb_triad_cal {
    float sf[3]; /* scale factors */
    float m[3];  /* misalignments Mx, My, Mz (paper eq. 4) */
    float b[3];  /* biases, SI units */
} ibb_triad_cal_t;

typedef struct ibb_log_header {
    char fw_version[16];
    char device_id[16];
    uint16_t epoch_hz;
    uint8_t accel_fs_g;
    uint8_t accel_flags;   /* bit0 HR */
    uint16_t accel_odr_hz;
    uint16_t gyro_fs_dps;
    uint16_t gyro_odr_hz;
    uint8_t mag_gain_code;
    uint8_t flags;         /* IBB_HDR_* */
    uint16_t mag_odr_dhz;
    float mount_c_vb[9];
    uint32_t cal_id;
    ibb_triad_cal_t cal_accel, cal_gyro, cal_mag;
} ibb_log_header_t;

typedef struct ibb_log_imu {
    uint64_t t_us;
    int16_t accel[3];
    int16_t gyro[3];
    int16_t mag[3];
    int16_t temp;
    uint16_t flags;
    uint32_t seq;
} ibb_log_imu_t;

/* CRC-32 (IEEE, reflected, zlib-compatible). Incremental: start with crc = 0. */
uint32_t ibb_crc32(uint32_t crc, const uint8_t *data, size_t len);

/* A header with the firmware defaults and identity calibration. */
void ibb_log_header_default(ibb_log_header_t *h);

/* File prologue (magic + version): writes IBB_LOG_FILE_HDR_LEN bytes. */
size_t ibb_log_write_prologue(uint8_t *out, size_t cap);
/* Checks a prologue: 0, or IBB_EBADMSG (bad magic) / IBB_ENOTSUP (version; *version set). */
int ibb_log_check_prologue(const uint8_t *in, size_t len, uint16_t *version);

/* Encoders: write one whole frame into out (cap bytes). Return the frame length, or a
 * negative IBB_E* (IBB_ENOSPC when cap is too small, IBB_EINVAL for a bad payload size). */
int ibb_log_frame(uint8_t type, const uint8_t *payload, size_t len, uint8_t *out, size_t cap);
int ibb_log_encode_header(const ibb_log_header_t *h, uint8_t *out, size_t cap);
int ibb_log_encode_imu(const ibb_log_imu_t *r, uint8_t *out, size_t cap);
int ibb_log_encode_uart(uint64_t t_us, const uint8_t *bytes, size_t n, uint8_t *out, size_t cap);
int ibb_log_encode_note(const char *text, size_t n, uint8_t *out, size_t cap);

/* Payload decoders: 0 or IBB_EBADMSG when the payload has the wrong size. */
int ibb_log_decode_header(const uint8_t *payload, size_t len, ibb_log_header_t *h);
int ibb_log_decode_imu(const uint8_t *payload, size_t len, ibb_log_imu_t *r);

/*
 * Streaming reader with resynchronisation. Feed it the file in chunks of any size; it calls
 * back once per good frame. It never allocates: frames are assembled in its own buffer.
 */
typedef struct ibb_log_stats {
    uint64_t bytes;            /* bytes fed */
    uint32_t records;          /* good frames */
    uint32_t bad_records;      /* frames that failed sync/length/CRC */
    uint64_t skipped_bytes;    /* bytes passed over while resynchronising */
    uint32_t unknown_records;  /* good frames of a type this reader does not know */
    int64_t first_error_offset; /* file offset of the first bad frame, -1 if none */
    bool truncated;            /* the input ended inside a frame */
} ibb_log_stats_t;

typedef void (*ibb_log_record_cb)(void *user, uint8_t type, const uint8_t *payload, size_t len,
                                  uint64_t file_offset);

typedef struct ibb_log_reader {
    uint8_t buf[IBB_LOG_MAX_PAYLOAD + IBB_LOG_FRAME_OVERHEAD];
    size_t have;               /* bytes in buf */
    uint64_t buf_offset;       /* file offset of buf[0] */
    ibb_log_stats_t stats;
    ibb_log_record_cb cb;
    void *user;
    bool in_bad;               /* inside a bad run (one bad_records count per run) */
} ibb_log_reader_t;

/* start_offset: the file offset of the first byte that will be fed (IBB_LOG_FILE_HDR_LEN
 * after the prologue was checked). */
void ibb_log_reader_init(ibb_log_reader_t *r, uint64_t start_offset, ibb_log_record_cb cb, void *user);
/* Good frames of the four known types are passed to cb (payload valid during the call only);
 * good frames of other types are only counted (unknown_records). A bad run (bytes that form no
 * good frame, however many) counts once in bad_records and all its bytes in skipped_bytes. */
void ibb_log_reader_feed(ibb_log_reader_t *r, const uint8_t *data, size_t len);
/* End of input. Left-over bytes that start a plausible frame are searched for a later complete
 * good frame (then they were a bad run); otherwise they are a truncated frame: truncated is set
 * and the bytes are skipped_bytes, not a bad record and not first_error_offset. */
void ibb_log_reader_finish(ibb_log_reader_t *r);

#ifdef __cplusplus
}
#endif
#endif
