/* libFuzzer target: noise on the link never opens a valve, and no sequence of valid
 * frames opens one while disarmed.
 * Input byte 0: bit 0 starts armed with known duties; bit 1 selects the mode.
 *  raw mode:        the rest is fed to the core as received bytes, a 1 ms tick every
 *                   16 bytes. A duty may change only when a frame passed the CRC (or
 *                   to 0 by the failsafe).
 *  structured mode: records [op][n][n bytes]: op%4 = 0 raw bytes, 1 a frame built
 *                   with a valid CRC from (seq, type, payload), 2 n*8 ticks, 3 a frame
 *                   with one byte flipped; op bit 2 on a VALVE frame also writes the
 *                   core's current session into it, as the CRC is completed. This lets
 *                   the fuzzer reach every message handler past the CRC. For whole
 *                   frames: a VALVE of four zero duties leaves every valve shut, and a
 *                   duty becomes non-zero only by a VALVE frame of the core's session.
 * Always: the core's duties are what the pins get, never above 1023, and 0 whenever
 * the core is not armed. ASan/UBSan catch the rest. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "falco_fw.h"
#include "falco_proto.h"

uint16_t falco_fw_host_pwm(uint8_t valve);

static void frame_in(uint8_t type, const uint8_t *p, uint8_t len, uint8_t seq, int flip)
{
    uint8_t f[FALCO_MAX_FRAME];
    uint8_t n = falco_frame_encode(f, seq, type, p, len), i;
    if (flip >= 0)
        f[2 + (unsigned)flip % (n - 2u)] ^= (uint8_t)(1u << ((unsigned)flip % 8u));
    for (i = 0; i < n; i++)
        falco_fw_rx_byte(f[i]);
}

static void check(const uint16_t *before, uint32_t ok_before, uint8_t fs_before, int raw)
{
    uint8_t v, tx[64];
    for (v = 0; v < 4; v++) {
        uint16_t d = falco_fw_duty(v);
        if (d != falco_fw_host_pwm(v) || d > FALCO_FW_DUTY_MAX)
            abort();
        if (!falco_fw_armed() && d)
            abort();
        if (raw && d != before[v] && falco_fw_stat(FALCO_STAT_FRAMES_OK) == ok_before
            && !(d == 0 && !fs_before && (falco_fw_flags() & FALCO_FLAG_FAILSAFE)))
            abort();
    }
    while (falco_fw_take_tx(tx, sizeof tx))
        ;
}

static void snapshot(uint16_t *before, uint32_t *ok, uint8_t *fs)
{
    uint8_t v;
    for (v = 0; v < 4; v++)
        before[v] = falco_fw_duty(v);
    *ok = falco_fw_stat(FALCO_STAT_FRAMES_OK);
    *fs = falco_fw_flags() & FALCO_FLAG_FAILSAFE;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t i;
    uint16_t before[4];
    uint32_t ok;
    uint8_t fs;
    falco_fw_init();
    if (!size)
        return 0;
    if (data[0] & 1u) {
        uint8_t key[4], d[FALCO_LEN_VALVE] = {0x90, 0x01, 0x2C, 0x01, 0xC8, 0x00, 0x64, 0x00, 0};
        falco_put32(key, FALCO_FW_ARM_KEY);
        frame_in(FALCO_T_ARM, key, 4, 0, -1);
        for (i = 0; i < FALCO_FW_ARM_WARNING_MS; i++)
            falco_fw_tick_1ms();
        d[8] = (uint8_t)falco_fw_stat(FALCO_STAT_SESSION);
        frame_in(FALCO_T_VALVE, d, FALCO_LEN_VALVE, 1, -1);
        if (!falco_fw_armed() || falco_fw_duty(0) != 400)
            abort();
    }
    if (!(data[0] & 2u)) {
        for (i = 1; i < size; i++) {
            snapshot(before, &ok, &fs);
            falco_fw_rx_byte(data[i]);
            if ((i & 15u) == 0)
                falco_fw_tick_1ms();
            check(before, ok, fs, 1);
        }
        return 0;
    }
    i = 1;
    while (i + 2 <= size) {
        uint8_t op = data[i] & 3u, n = data[i + 1];
        const uint8_t *p = data + i + 2;
        size_t k;
        if (i + 2u + n > size)
            n = (uint8_t)(size - i - 2u);
        snapshot(before, &ok, &fs);
        switch (op) {
        case 0:
            for (k = 0; k < n; k++)
                falco_fw_rx_byte(p[k]);
            check(before, ok, fs, 1);
            break;
        case 1:
        case 3:
            if (n >= 2) {
                uint8_t len = (uint8_t)(n - 2u) > FALCO_MAX_PAYLOAD ? FALCO_MAX_PAYLOAD : (uint8_t)(n - 2u);
                uint8_t pl[FALCO_MAX_PAYLOAD], sess = (uint8_t)falco_fw_stat(FALCO_STAT_SESSION), v;
                int valve = p[1] == FALCO_T_VALVE && len == FALCO_LEN_VALVE && op == 1;
                memcpy(pl, p + 2, len);
                if ((data[i] & 4u) && p[1] == FALCO_T_VALVE && len == FALCO_LEN_VALVE)
                    pl[8] = sess;
                frame_in(p[1], pl, len, p[0], op == 3 ? (int)(p[0] ^ p[1]) : -1);
                if (valve && !(pl[0] | pl[1] | pl[2] | pl[3] | pl[4] | pl[5] | pl[6] | pl[7])) {
                    for (v = 0; v < 4; v++)
                        if (falco_fw_duty(v))
                            abort();      /* a shut is honoured whatever its seq or session */
                }
                for (v = 0; v < 4; v++)
                    if (falco_fw_duty(v) && falco_fw_duty(v) != before[v] && (!valve || pl[8] != sess))
                        abort();          /* opened by something else than a frame of the session */
            }
            check(before, ok, fs, op == 3);
            break;
        default:
            for (k = 0; k < 8u * n; k++)
                falco_fw_tick_1ms();
            check(before, ok, fs, 0);
            break;
        }
        i += 2u + n;
    }
    return 0;
}
