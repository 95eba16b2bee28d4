/* tests/support_weights.h - crafting weights files for the tests, as a
 * careless or hostile user with a hex editor would: numbers changed in a
 * saved file, the checksum recomputed so that only the contents are wrong. */
#ifndef SSLRL_TEST_SUPPORT_WEIGHTS_H
#define SSLRL_TEST_SUPPORT_WEIGHTS_H

#include <stddef.h>
#include <stdint.h>

#include "sslrl/weights.h"

/* CRC-32 (IEEE 802.3), bit by bit: independent of the library's. */
uint32_t sslrl_test_crc32(const uint8_t *p, size_t n);
/* Recomputes the checksum in the last 4 bytes of a weights file image. */
void sslrl_test_fix_crc(uint8_t *b, size_t len);
/* Replaces every little-endian double equal to `from` in the first 1 KiB
 * (the header: world and training record) of the file at path by `to`,
 * fixes the checksum and writes the file back in place. Returns how many
 * were replaced (0: none found, -1: I/O error). */
int sslrl_test_patch_weights(const char *path, double from, double to);

/* A value calibration of n knots with these columns, fitted on `episodes`
 * episodes (first seed 0); every other byte zero. */
void sslrl_test_calibration(sslrl_value_calibration *c, int n, int episodes, const double *time,
                            const double *value, const double *cost, const double *goal,
                            const double *steps);

#endif
