/* sslrl/error.h - return codes shared by every sslrl module.
 *
 * Every function that can fail returns one of these (0 on success, a
 * negative code on failure) and fills its out-parameters only on success.
 */
#ifndef SSLRL_ERROR_H
#define SSLRL_ERROR_H

#ifdef __cplusplus
extern "C" {
#endif

enum {
    SSLRL_OK = 0,
    SSLRL_EINVAL = -1,     /* an argument is NULL, out of range or not finite */
    SSLRL_ENOMEM = -2,     /* an allocation failed */
    SSLRL_EIO = -3,        /* a file could not be opened, read or written */
    SSLRL_EFORMAT = -4,    /* a file is not an sslrl weights file (bad magic) */
    SSLRL_EVERSION = -5,   /* a weights file of an unsupported format version */
    SSLRL_ECHECKSUM = -6,  /* a weights file whose checksum does not match */
    SSLRL_ETRUNCATED = -7, /* a weights file that ends early */
    SSLRL_EMISMATCH = -8,  /* a weights file for another experiment or net shape */
    SSLRL_ETHREAD = -9,    /* a worker thread could not be started */
    SSLRL_ENOSTART = -10   /* no episode start state found: the field leaves no room */
};

/* A static, human-readable name for a return code ("invalid argument", ...).
 * Never NULL; unknown codes give "unknown error". */
const char *sslrl_strerror(int code);

#ifdef __cplusplus
}
#endif
#endif
