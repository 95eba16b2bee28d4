/* Crafting weights files for the tests (tests/support_weights.h). */
#include "support_weights.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

uint32_t sslrl_test_crc32(const uint8_t *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    while (n--) {
        c ^= *p++;
        for (int k = 0; k < 8; k++)
            c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return ~c;
}

void sslrl_test_fix_crc(uint8_t *b, size_t len)
{
    uint32_t c = sslrl_test_crc32(b, len - 4);
    for (int i = 0; i < 4; i++)
        b[len - 4 + (size_t)i] = (uint8_t)(c >> (8 * i));
}

static void le_bytes(double d, uint8_t out[8])
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    for (int i = 0; i < 8; i++)
        out[i] = (uint8_t)(v >> (8 * i));
}

int sslrl_test_patch_weights(const char *path, double from, double to)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return -1;
    uint8_t *b = NULL;
    size_t len = 0, cap = 0, n;
    uint8_t chunk[4096];
    while ((n = fread(chunk, 1, sizeof chunk, fp)) > 0) {
        if (len + n > cap) {
            cap = (len + n) * 2;
            uint8_t *nb = realloc(b, cap);
            if (!nb) {
                free(b);
                fclose(fp);
                return -1;
            }
            b = nb;
        }
        memcpy(b + len, chunk, n);
        len += n;
    }
    fclose(fp);
    uint8_t f8[8], t8[8];
    le_bytes(from, f8);
    le_bytes(to, t8);
    int count = 0;
    size_t end = len < 1024 + 8 ? (len > 8 ? len - 8 : 0) : 1024;
    for (size_t i = 0; i + 8 <= len - 4 && i <= end; i++) {
        if (memcmp(b + i, f8, 8) == 0) {
            memcpy(b + i, t8, 8);
            count++;
            i += 7;
        }
    }
    if (count > 0) {
        sslrl_test_fix_crc(b, len);
        fp = fopen(path, "wb");
        if (!fp || fwrite(b, 1, len, fp) != len)
            count = -1;
        if (fp && fclose(fp) != 0)
            count = -1;
    }
    free(b);
    return count;
}

void sslrl_test_calibration(sslrl_value_calibration *c, int n, int episodes, const double *time,
                            const double *value, const double *cost, const double *goal,
                            const double *steps)
{
    memset(c, 0, sizeof *c);
    c->n = n;
    c->episodes = episodes;
    for (int k = 0; k < n; k++) {
        c->time[k] = time[k];
        c->value[k] = value[k];
        c->cost[k] = cost[k];
        c->goal[k] = goal[k];
        c->steps[k] = steps[k];
    }
}
