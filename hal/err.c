#include "hal/err.h"

const char *ibb_strerror(int err)
{
    switch (err) {
    case IBB_OK: return "OK";
    case IBB_EIO: return "EIO";
    case IBB_ETIMEDOUT: return "ETIMEDOUT";
    case IBB_ENODEV: return "ENODEV";
    case IBB_EINVAL: return "EINVAL";
    case IBB_EAGAIN: return "EAGAIN";
    case IBB_ESTALE: return "ESTALE";
    case IBB_EBADMSG: return "EBADMSG";
    case IBB_ENOSPC: return "ENOSPC";
    case IBB_ERANGE: return "ERANGE";
    case IBB_ENOTSUP: return "ENOTSUP";
    case IBB_ENOENT: return "ENOENT";
    case IBB_EBUSY: return "EBUSY";
    case IBB_ENAK: return "ENAK";
    default: return "E?";
    }
}
