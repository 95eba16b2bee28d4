#include "sslrl/error.h"

#include <stdarg.h>
#include <stdio.h>

#include "error_internal.h"

void sslrl__say(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || errlen == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

const char *sslrl_strerror(int code)
{
    switch (code) {
    case SSLRL_OK: return "success";
    case SSLRL_EINVAL: return "invalid argument";
    case SSLRL_ENOMEM: return "out of memory";
    case SSLRL_EIO: return "input/output error";
    case SSLRL_EFORMAT: return "not an sslrl weights file";
    case SSLRL_EVERSION: return "unsupported weights format version";
    case SSLRL_ECHECKSUM: return "checksum mismatch";
    case SSLRL_ETRUNCATED: return "file truncated";
    case SSLRL_EMISMATCH: return "mismatched experiment or shape";
    case SSLRL_ETHREAD: return "thread creation failed";
    case SSLRL_ENOSTART: return "no room on the field to place an episode's start";
    default: return "unknown error";
    }
}
