/* proto_check: the C codec of common/proto.c on the host, for the tests.
 *
 * Reads lines from stdin and answers each on stdout:
 *   "E <hex>"  -> the COBS frame of that payload with its CRC-16 appended (delimiter
 *                 included), in hex;
 *   "D <hex>"  -> a frame without its delimiter: "<payload hex> <crc ok 0/1>", or "-"
 *                 when it is not COBS;
 *   "C <hex>"  -> the CRC-16 and the CRC-8 of the bytes, in hex.
 */
#include <stdio.h>
#include <string.h>

#include "proto.h"

static int unhex(const char *s, uint8_t *out, int max)
{
    int n = 0;
    unsigned v;
    while (*s && *s != '\n' && n < max && sscanf(s, "%2x", &v) == 1) {
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static void hex(const uint8_t *p, int n)
{
    for (int k = 0; k < n; k++)
        printf("%02x", p[k]);
}

int main(void)
{
    char line[2048];
    uint8_t in[600], out[700];
    while (fgets(line, sizeof line, stdin)) {
        int n = unhex(line + 2, in, 250);
        if (line[0] == 'E') {
            put_u16(in + n, crc16(in, (uint8_t)n));
            hex(out, cobs_encode(in, (uint8_t)(n + 2), out));
        } else if (line[0] == 'D') {
            int16_t len = cobs_decode(in, (uint8_t)n);
            if (len < 0) {
                printf("-");
            } else {
                hex(in, len);
                printf(" %d", len >= 2 && crc16(in, (uint8_t)(len - 2)) == get_u16(in + len - 2));
            }
        } else if (line[0] == 'C') {
            printf("%04x %02x", crc16(in, (uint8_t)n), crc8(in, (uint8_t)n));
        }
        printf("\n");
        fflush(stdout);
    }
    return 0;
}
