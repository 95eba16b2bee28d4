/* Library-private: writing a one-line explanation into a caller's buffer. */
#ifndef SSLRL_ERROR_INTERNAL_H
#define SSLRL_ERROR_INTERNAL_H

#include <stddef.h>

/* printf into err (errlen bytes); nothing when err is NULL or errlen 0. */
void sslrl__say(char *err, size_t errlen, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

#endif
