/* Host unit tests of the portable core, built with AddressSanitizer and UBSan.
 * Usage: test_core tests/vectors/link_frames.txt
 * Part 1 decodes the shared vectors exactly as tests/test_protocol.py does; part 2
 * drives the core tick by tick (arming, failsafe, rejections). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "falco_fw.h"
#include "falco_proto.h"

uint16_t falco_fw_host_pwm(uint8_t valve);
uint8_t falco_fw_host_buzzer(void);

static int failures, checks;
#define CHECK(cond, ...) do { checks++; if (!(cond)) { failures++; \
    fprintf(stderr, "%s:%d: FAILED %s: ", __FILE__, __LINE__, #cond); fprintf(stderr, __VA_ARGS__); \
    fputc('\n', stderr); } } while (0)

/* ------------------------------------------------------------------ helpers */

static size_t unhex(const char *s, uint8_t *out, size_t max)
{
    size_t n = 0;
    if (strcmp(s, "-") == 0)
        return 0;
    while (s[0] && s[1] && n < max) {
        unsigned v;
        if (sscanf(s, "%2x", &v) != 1)
            break;
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static int draining = 1;
static void drain(void);

/* Bytes in, then the answers out (as the UART would carry them). */
static void feed(const uint8_t *d, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        falco_fw_rx_byte(d[i]);
    if (draining)
        drain();
}

static void tick(unsigned n)
{
    while (n--) {
        falco_fw_tick_1ms();
        if (draining)
            drain();
    }
}

static uint8_t host_seq;

static size_t frame(uint8_t *out, uint8_t type, const uint8_t *payload, uint8_t len)
{
    return falco_frame_encode(out, host_seq++, type, payload, len);
}

static void valve_payload(uint8_t *p, uint16_t a, uint16_t b, uint16_t c, uint16_t d, uint8_t session)
{
    falco_put16(p, a); falco_put16(p + 2, b); falco_put16(p + 4, c); falco_put16(p + 6, d);
    p[8] = session;
}

static void send_valve_in(uint8_t session, uint16_t a, uint16_t b, uint16_t c, uint16_t d)
{
    uint8_t p[FALCO_LEN_VALVE], f[FALCO_MAX_FRAME];
    valve_payload(p, a, b, c, d, session);
    feed(f, frame(f, FALCO_T_VALVE, p, FALCO_LEN_VALVE));
}

static struct rx_s { int status, telemetry, pong; uint8_t result, flags, ack, session; uint8_t tel[32], pongp[10]; } rx;

/* As the host does: in the session of the latest STATUS. */
static void send_valve(uint16_t a, uint16_t b, uint16_t c, uint16_t d)
{
    send_valve_in(rx.session, a, b, c, d);
}

static void send_key(uint8_t type, uint32_t key)
{
    uint8_t p[4], f[FALCO_MAX_FRAME];
    falco_put32(p, key);
    feed(f, frame(f, type, p, 4));
}

static void send_empty(uint8_t type)
{
    uint8_t f[FALCO_MAX_FRAME];
    feed(f, frame(f, type, NULL, 0));
}

/* Decode whatever the core has queued; remember the last STATUS and TELEMETRY. */
static falco_parser_t host_parser;

static void drain(void)
{
    uint8_t buf[16];
    size_t n, i;
    falco_frame_t f;
    while ((n = falco_fw_take_tx(buf, sizeof buf)) > 0)
        for (i = 0; i < n; i++)
            if (falco_parser_push(&host_parser, buf[i], &f)) {
                if (f.type == FALCO_T_STATUS && f.len == FALCO_LEN_STATUS) {
                    rx.status++; rx.flags = f.payload[0]; rx.result = f.payload[1]; rx.ack = f.payload[2];
                    rx.session = f.payload[11];
                } else if (f.type == FALCO_T_TELEMETRY && f.len == FALCO_LEN_TELEMETRY) {
                    rx.telemetry++; memcpy(rx.tel, f.payload, 32);
                } else if (f.type == FALCO_T_PONG && f.len == FALCO_LEN_PONG) {
                    rx.pong++; memcpy(rx.pongp, f.payload, 10);
                }
            }
}

static void reset(void)
{
    falco_fw_init();
    falco_parser_init(&host_parser);
    memset(&rx, 0, sizeof rx);
    host_seq = 0;
}

static int all_shut(void)
{
    uint8_t v;
    for (v = 0; v < 4; v++)
        if (falco_fw_duty(v) || falco_fw_host_pwm(v))
            return 0;
    return 1;
}

static void arm(void)
{
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    tick(FALCO_FW_ARM_WARNING_MS);
}

/* ---------------------------------------------------------- shared vectors */

static unsigned fields_of(uint8_t type, const uint8_t *p, uint8_t len, unsigned long *out)
{
    /* Field widths in wire order, as docs/protocol.md's table. */
    static const char *layouts[] = {"\x01" "22221", "\x02" "4", "\x03" "", "\x04" "4",
                                    "\x81" "11122221", "\x82" "11222222222224222", "\x84" "4222"};
    static const uint8_t lens[] = {FALCO_LEN_VALVE, FALCO_LEN_ARM, FALCO_LEN_DISARM, FALCO_LEN_PING,
                                   FALCO_LEN_STATUS, FALCO_LEN_TELEMETRY, FALCO_LEN_PONG};
    unsigned i, n = 0, off = 0;
    for (i = 0; i < sizeof layouts / sizeof *layouts; i++) {
        const char *w;
        if ((uint8_t)layouts[i][0] != type)
            continue;
        CHECK(len == lens[i], "type %02x: %u payload bytes in the vector, the core's length is %u", type, len, lens[i]);
        for (w = layouts[i] + 1; *w && off < len; w++) {
            unsigned width = (unsigned)(*w - '0');
            out[n++] = width == 1 ? p[off] : width == 2 ? falco_get16(p + off) : falco_get32(p + off);
            off += width;
        }
        CHECK(off == len, "type %02x: layout covers %u of %u bytes", type, off, len);
    }
    return n;
}

static void test_vectors(const char *path)
{
    FILE *fp = fopen(path, "r");
    char line[1024];
    int n_c = 0, n_f = 0, n_s = 0;
    CHECK(fp != NULL, "cannot open %s", path);
    if (!fp)
        return;
    while (fgets(line, sizeof line, fp)) {
        char kind[4], name[64], hex[512], a[128], b[128], c[512], d[512];
        uint8_t data[256], payload[64];
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (sscanf(line, "%3s", kind) != 1)
            continue;
        if (kind[0] == 'C') {
            unsigned crc;
            size_t n;
            sscanf(line, "%*s %511s %x", hex, &crc);
            n = unhex(hex, data, sizeof data);
            CHECK(falco_crc16(data, n, 0xFFFF) == crc, "crc of %s", hex);
            n_c++;
        } else if (kind[0] == 'F') {
            unsigned seq, type;
            size_t n, plen, i, nf = 0;
            falco_parser_t p;
            falco_frame_t f;
            int got = 0;
            uint8_t enc[FALCO_MAX_FRAME];
            unsigned long want[32], have[32];
            char *tok;
            sscanf(line, "%*s %63s %511s %u %x %127s %511s", name, hex, &seq, &type, a, d);
            n = unhex(hex, data, sizeof data);
            plen = unhex(a, payload, sizeof payload);
            falco_parser_init(&p);
            for (i = 0; i < n; i++)
                got += falco_parser_push(&p, data[i], &f);
            CHECK(got == 1, "%s: %d frames", name, got);
            if (got == 1)
                CHECK(f.seq == seq && f.type == type && f.len == plen && memcmp(f.payload, payload, plen) == 0,
                      "%s: decoded seq %u type %02x len %u", name, f.seq, f.type, f.len);
            if (strcmp(d, "-"))
                for (tok = strtok(d, ","); tok && nf < 32; tok = strtok(NULL, ","))
                    want[nf++] = strtoul(tok, NULL, 10);
            {
                unsigned nh = fields_of((uint8_t)type, payload, (uint8_t)plen, have);
                CHECK(nh == nf, "%s: %u fields, vector has %zu", name, nh, nf);
                for (i = 0; i < nf && i < nh; i++)
                    CHECK(have[i] == want[i], "%s field %zu: %lu != %lu", name, i, have[i], want[i]);
            }
            CHECK(falco_frame_encode(enc, (uint8_t)seq, (uint8_t)type, payload, (uint8_t)plen) == n
                  && memcmp(enc, data, n) == 0, "%s: encoding differs", name);
            CHECK(p.crc_errors == 0 && p.resyncs == 0 && p.dropped_bytes == 0, "%s: counters", name);
            n_f++;
        } else if (kind[0] == 'S') {
            unsigned ok, crc, len, rs, dropped;
            size_t n, i, k;
            falco_parser_t p;
            falco_frame_t f;
            char got[512] = "", *w = got;
            sscanf(line, "%*s %63s %511s %u %u %u %u %u %511s", name, hex, &ok, &crc, &len, &rs, &dropped, c);
            n = unhex(hex, data, sizeof data);
            falco_parser_init(&p);
            for (i = 0; i < n; i++)
                if (falco_parser_push(&p, data[i], &f)) {
                    w += sprintf(w, "%s%u:%02x:", w == got ? "" : ";", f.seq, f.type);
                    if (!f.len)
                        w += sprintf(w, "-");
                    for (k = 0; k < f.len; k++)
                        w += sprintf(w, "%02x", f.payload[k]);
                }
            if (w == got)
                strcpy(got, "-");
            CHECK(strcmp(got, c) == 0, "%s: frames %s, vector %s", name, got, c);
            CHECK(p.frames_ok == ok && p.crc_errors == crc && p.len_errors == len && p.resyncs == rs
                  && p.dropped_bytes == dropped, "%s: counters %u %u %u %u %u", name, p.frames_ok,
                  p.crc_errors, p.len_errors, p.resyncs, p.dropped_bytes);
            n_s++;
        }
        (void)b;
    }
    fclose(fp);
    CHECK(n_c >= 1 && n_f >= 8 && n_s >= 8, "vector file too small: %d %d %d", n_c, n_f, n_s);
    printf("vectors: %d crc, %d frames, %d streams\n", n_c, n_f, n_s);
}

/* Every single-byte error of a VALVE frame, and every burst of 1..16 bits of a PING
 * frame, fails the CRC. */
static void test_crc_detection(void)
{
    uint8_t f[FALCO_MAX_FRAME], p[FALCO_LEN_VALVE] = {100, 0, 54, 1, 252, 3, 255, 3, 42};
    uint8_t n = falco_frame_encode(f, 7, FALCO_T_VALVE, p, FALCO_LEN_VALVE);
    unsigned pos, val, len, start, pat, misses = 0;
    uint16_t good;
    for (pos = 2; pos < n; pos++)
        for (val = 0; val < 256; val++) {
            uint8_t g[FALCO_MAX_FRAME];
            if (val == f[pos])
                continue;
            memcpy(g, f, n);
            g[pos] = (uint8_t)val;
            if (falco_crc16(g + 2, n - 4u, 0xFFFF) == (uint16_t)((g[n - 2] << 8) | g[n - 1]))
                misses++;
        }
    CHECK(misses == 0, "%u single-byte errors undetected", misses);
    n = falco_frame_encode(f, 3, FALCO_T_PING, p, 4);
    good = falco_crc16(f + 2, n - 4u, 0xFFFF);
    (void)good;
    for (len = 1; len <= 16; len++)
        for (start = 0; start + len <= 8u * (n - 2u); start++)
            for (pat = 0; pat < (1u << len); pat++) {
                uint8_t g[FALCO_MAX_FRAME];
                unsigned bit;
                if (!(pat & 1u) || !(pat >> (len - 1)))
                    continue;             /* a burst of exactly len bits starts and ends with an error */
                memcpy(g, f, n);
                for (bit = 0; bit < len; bit++)
                    if (pat >> bit & 1u) {
                        unsigned b = 16u + start + bit;      /* after the sync bytes, MSB first */
                        g[b / 8] ^= (uint8_t)(0x80u >> (b % 8));
                    }
                if (falco_crc16(g + 2, n - 4u, 0xFFFF) == (uint16_t)((g[n - 2] << 8) | g[n - 1]))
                    misses++;
            }
    CHECK(misses == 0, "%u bursts undetected", misses);
}

/* ---------------------------------------------------------------- behaviour */

static void test_boot_and_disarmed(void)
{
    unsigned i;
    reset();
    CHECK(!falco_fw_armed() && all_shut() && !falco_fw_host_buzzer(), "boot state");
    CHECK(falco_fw_flags() & FALCO_FLAG_FAILSAFE, "boots in failsafe (no command yet)");
    for (i = 0; i < 50; i++) {
        send_valve(1023, 800, 500, 310);
        tick(7);
        CHECK(all_shut(), "disarmed, iteration %u", i);
    }
    drain();
    CHECK(rx.status == 50 && rx.result == FALCO_R_NOT_ARMED, "heartbeats answered not_armed (%d, %u)",
          rx.status, rx.result);
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ 1u);
    tick(FALCO_FW_ARM_WARNING_MS + 10);
    drain();
    CHECK(!falco_fw_armed() && rx.result == FALCO_R_BAD_KEY && !falco_fw_host_buzzer(), "wrong key refused");
    CHECK(falco_fw_stat(FALCO_STAT_REJECTS) == 1, "reject counted");
}

static void test_arming_warning(void)
{
    unsigned t, beeps = 0, last = 0;
    reset();
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    drain();
    CHECK(rx.result == FALCO_R_OK && (rx.flags & FALCO_FLAG_ARMING), "arming starts");
    for (t = 1; t < FALCO_FW_ARM_WARNING_MS; t++) {
        send_valve(900, 900, 900, 900);  /* heartbeats during the warning do not open anything */
        falco_fw_tick_1ms();
        if (falco_fw_host_buzzer() && !last)
            beeps++;
        last = falco_fw_host_buzzer();
        if (falco_fw_armed() || !all_shut()) {
            CHECK(0, "armed or open at %u ms, before the %u ms warning", t, FALCO_FW_ARM_WARNING_MS);
            break;
        }
    }
    CHECK(beeps >= FALCO_FW_ARM_WARNING_MS / (2 * FALCO_FW_BEEP_MS) - 1, "buzzer beeped %u times", beeps);
    falco_fw_tick_1ms();
    CHECK(falco_fw_armed() && !falco_fw_host_buzzer(), "armed exactly after the warning");
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(falco_fw_armed(), "a second ARM changes nothing");
    send_valve(400, 500, 600, 700);
    CHECK(falco_fw_duty(0) == 400 && falco_fw_duty(1) == 500 && falco_fw_duty(2) == 600
          && falco_fw_duty(3) == 700 && falco_fw_host_pwm(3) == 700, "commands apply when armed");
    send_empty(FALCO_T_DISARM);
    CHECK(!falco_fw_armed() && all_shut(), "disarm shuts at once");
}

static void test_failsafe_tick_by_tick(void)
{
    unsigned t;
    reset();
    arm();
    send_valve(500, 600, 700, 800);
    for (t = 1; t < FALCO_FW_FAILSAFE_MS; t++) {
        falco_fw_tick_1ms();
        if (falco_fw_duty(0) != 500) {
            CHECK(0, "shut early at %u ms", t);
            break;
        }
    }
    CHECK(falco_fw_duty(3) == 800 && !(falco_fw_flags() & FALCO_FLAG_FAILSAFE), "open at 99 ms");
    falco_fw_tick_1ms();
    CHECK(all_shut() && (falco_fw_flags() & FALCO_FLAG_FAILSAFE) && falco_fw_armed(),
          "all shut at the 100th ms, still armed");
    tick(500);
    CHECK(all_shut(), "stays shut");
    send_valve(310, 0, 0, 1000);
    CHECK(all_shut() && rx.result == FALCO_R_STALE_SESSION, "the first command after it is of the old session");
    send_valve(310, 0, 0, 1000);
    CHECK(falco_fw_duty(0) == 310 && falco_fw_duty(3) == 1023 && !(falco_fw_flags() & FALCO_FLAG_FAILSAFE),
          "next valid command reopens (soft channel full above %u)", FALCO_FW_SOFT_FULL);
    /* Commands at 50 Hz keep it open indefinitely. */
    for (t = 0; t < 100; t++) {
        send_valve(600, 600, 600, 600);
        tick(20);
    }
    CHECK(falco_fw_duty(1) == 600, "50 Hz stream never fails safe");
}

static void test_bad_frames_never_change_a_duty(void)
{
    uint8_t p[FALCO_LEN_VALVE], f[FALCO_MAX_FRAME], g[FALCO_MAX_FRAME * 2];
    size_t n, i, bit;
    reset();
    arm();
    send_valve(400, 500, 600, 700);
    /* bit flips of a command that would change every duty */
    valve_payload(p, 1, 2, 3, 4, rx.session);
    n = frame(f, FALCO_T_VALVE, p, FALCO_LEN_VALVE);
    for (bit = 16; bit < 8 * n; bit++) {
        memcpy(g, f, n);
        g[bit / 8] ^= (uint8_t)(1u << (bit % 8));
        feed(g, n);
        CHECK(falco_fw_duty(0) == 400 && falco_fw_duty(3) == 700, "bit %zu flipped changed a duty", bit);
    }
    /* truncations */
    for (i = 1; i < n; i++) {
        feed(f, i);
        CHECK(falco_fw_duty(1) == 500, "truncated to %zu bytes changed a duty", i);
        feed((const uint8_t *)"\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00"
             "\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00", 40);
    }
    /* out of range: whole frame refused */
    falco_put16(p + 6, 1024);
    feed(f, frame(f, FALCO_T_VALVE, p, FALCO_LEN_VALVE));
    drain();
    CHECK(falco_fw_duty(0) == 400 && rx.result == FALCO_R_BAD_VALUE, "duty 1024 refused");
    /* wrong length for the type */
    feed(f, frame(f, FALCO_T_VALVE, p, 6));
    drain();
    CHECK(falco_fw_duty(0) == 400 && rx.result == FALCO_R_BAD_LENGTH, "short valve payload refused");
    feed(f, frame(f, FALCO_T_VALVE, p, 8));     /* the 1.0 layout, without a session byte */
    drain();
    CHECK(falco_fw_duty(0) == 400 && rx.result == FALCO_R_BAD_LENGTH, "8-byte valve payload refused");
    /* duplicate and old: replaying an earlier command never brings its duty back */
    valve_payload(p, 111, 111, 111, 111, rx.session);
    n = frame(f, FALCO_T_VALVE, p, FALCO_LEN_VALVE);
    feed(f, n);
    CHECK(falco_fw_duty(0) == 111, "fresh command applies");
    send_valve(222, 222, 222, 222);
    feed(f, n);
    drain();
    CHECK(falco_fw_duty(0) == 222 && rx.result == FALCO_R_STALE_SEQ, "replayed old frame refused");
    send_valve(333, 333, 333, 333);
    host_seq--;
    send_valve(444, 444, 444, 444);
    drain();
    CHECK(falco_fw_duty(0) == 333 && rx.result == FALCO_R_STALE_SEQ, "duplicate seq refused");
    /* garbage, then a valid frame: accepted at its last byte */
    for (i = 0; i < 200; i++)
        g[i % sizeof g] = (uint8_t)(i * 37u + 0xA5u);
    feed(g, sizeof g);
    CHECK(falco_fw_duty(0) == 333, "garbage changed a duty");
    feed((const uint8_t *)"\xA5\x5A\x20", 3);    /* a false header right before the frame */
    send_valve(555, 555, 555, 555);
    CHECK(falco_fw_duty(0) == 555, "frame after garbage accepted within one frame");
}

static void test_telemetry_ping_and_tx_queue(void)
{
    unsigned i;
    reset();
    falco_fw_note_watchdog_reset();
    tick(FALCO_FW_TELEMETRY_MS - 1);
    drain();
    CHECK(rx.telemetry == 0, "no telemetry before 100 ms");
    tick(1);
    drain();
    CHECK(rx.telemetry == 1 && (rx.tel[0] & FALCO_FLAG_WDT_RESET) && falco_get32(rx.tel + 24) == 100,
          "telemetry at 100 ms with uptime and the watchdog flag");
    send_key(FALCO_T_PING, 0xDEADBEEFu);
    drain();
    CHECK(rx.pong == 1 && falco_get32(rx.pongp) == 0xDEADBEEFu && falco_get16(rx.pongp + 6) == FALCO_FW_ARM_WARNING_MS
          && falco_get16(rx.pongp + 8) == FALCO_FW_FAILSAFE_MS, "pong echoes the token and the constants");
    /* Nobody transmits: the queue fills and whole frames are dropped, never halves. */
    draining = 0;
    for (i = 0; i < 20; i++)
        send_valve(0, 0, 0, 0);
    draining = 1;
    CHECK(falco_fw_stat(FALCO_STAT_TX_DROPPED) > 0 && falco_fw_stat(FALCO_STAT_TX_PENDING) <= FALCO_FW_TX_QUEUE,
          "full queue drops frames");
    rx.status = 0;
    drain();
    CHECK(rx.status == (int)(FALCO_FW_TX_QUEUE / (FALCO_OVERHEAD + FALCO_LEN_STATUS)) && host_parser.crc_errors == 0
          && host_parser.resyncs == 0,
          "what was queued decodes cleanly (%d frames)", rx.status);
}

/* Issue 14, finding 2: one injected VALVE frame far ahead in sequence must not lock the
 * host's shuts out until the failsafe. */
static void test_a_forged_seq_cannot_lock_out_the_hosts_shut(void)
{
    uint8_t forged_seq;
    reset();
    arm();
    send_valve(300, 300, 300, 300);
    forged_seq = (uint8_t)(host_seq + 126u);       /* 127 ahead of the last accepted */
    {
        uint8_t keep = host_seq;
        host_seq = forged_seq;
        send_valve(1023, 1023, 1023, 1023);
        host_seq = keep;
    }
    CHECK(falco_fw_duty(0) == 1023 && falco_fw_duty(3) == 1023, "the forged frame applied");
    send_valve(200, 200, 200, 200);
    drain();
    CHECK(rx.result == FALCO_R_STALE_SEQ && falco_fw_duty(0) == 1023, "a non-zero command behind it is old");
    tick(1);
    send_valve(0, 0, 0, 0);
    drain();
    CHECK(rx.result == FALCO_R_OK && all_shut() && !(falco_fw_flags() & FALCO_FLAG_FAILSAFE),
          "the host's shut applies at once, not by the failsafe (result %u)", rx.result);
    CHECK(falco_fw_stat(FALCO_STAT_MS_SINCE_COMMAND) == 0, "the shut fed the failsafe timer");
    send_valve(400, 400, 400, 400);
    drain();
    CHECK(rx.result == FALCO_R_OK && falco_fw_duty(0) == 400, "the host's stream is heard again after its shut");
    /* A shut with a duplicate sequence number still shuts. */
    host_seq--;
    send_valve(0, 0, 0, 0);
    CHECK(all_shut(), "a duplicate shut shuts");
}

/* DISARM is not sequence-checked: whatever its SEQ (duplicate, far behind), it disarms. */
static void test_disarm_whatever_its_seq(void)
{
    unsigned k;
    static const uint8_t offsets[] = {0u, 1u, 127u, 128u, 200u, 255u};
    for (k = 0; k < sizeof offsets; k++) {
        uint8_t keep;
        reset();
        arm();
        send_valve(700, 700, 700, 700);
        keep = host_seq;
        host_seq = (uint8_t)(keep - 1u + offsets[k]);   /* offset 0: the valve frame's own seq */
        send_empty(FALCO_T_DISARM);
        drain();
        CHECK(!falco_fw_armed() && all_shut() && rx.result == FALCO_R_OK, "DISARM at seq offset %u", offsets[k]);
    }
}

static uint8_t core_session(void)
{
    return (uint8_t)falco_fw_stat(FALCO_STAT_SESSION);
}

/* The session changes at an accepted ARM, at a failsafe and at DISARM, never otherwise,
 * and every STATUS reports it. */
static void test_session_changes(void)
{
    uint8_t s0, s1, s2, s3;
    unsigned t;
    reset();
    s0 = core_session();
    send_key(FALCO_T_PING, 5u);
    send_valve(0, 0, 0, 0);
    CHECK(core_session() == s0 && rx.session == s0, "a ping or a shut keeps the session");
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ 2u);
    CHECK(core_session() == s0, "a refused ARM keeps the session");
    tick(37);                                    /* a new boot's ARM comes at another millisecond */
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    s1 = core_session();
    CHECK(s1 != s0 && rx.session == s1, "ARM: new session %u (was %u), reported %u", s1, s0, rx.session);
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(core_session() == s1, "a second ARM while arming keeps the session");
    for (t = 0; t < FALCO_FW_ARM_WARNING_MS; t += 20) {
        send_valve(0, 0, 0, 0);
        tick(20);
    }
    CHECK(falco_fw_armed() && core_session() == s1, "arming to armed keeps the session");
    send_valve(300, 300, 300, 300);
    CHECK(falco_fw_duty(0) == 300, "a command in the session applies");
    tick(FALCO_FW_FAILSAFE_MS);
    s2 = core_session();
    CHECK(all_shut() && s2 != s1, "failsafe: new session %u", s2);
    send_valve(310, 310, 310, 310);             /* the host still has the session of before */
    CHECK(rx.result == FALCO_R_STALE_SESSION && rx.session == s2 && all_shut(), "refused, and told the session");
    send_valve(320, 320, 320, 320);
    CHECK(rx.result == FALCO_R_OK && falco_fw_duty(0) == 320, "the next command applies");
    send_empty(FALCO_T_DISARM);
    s3 = core_session();
    CHECK(s3 != s2 && rx.session == s3, "DISARM: new session");
}

/* Issue 14, finding 2: a VALVE frame recorded before a failsafe, replayed after it, was
 * accepted (any SEQ but the last is accepted in failsafe) and re-opened a valve. */
static void test_replay_after_a_failsafe_never_reopens(void)
{
    uint8_t rec[20][FALCO_MAX_FRAME], recn[20], p[FALCO_LEN_VALVE];
    unsigned k, old_session;
    reset();
    arm();
    for (k = 0; k < 20; k++) {
        valve_payload(p, (uint16_t)(500u + k), 0, 0, (uint16_t)(600u + k), rx.session);
        recn[k] = (uint8_t)frame(rec[k], FALCO_T_VALVE, p, FALCO_LEN_VALVE);
        feed(rec[k], recn[k]);
        tick(20);
    }
    CHECK(falco_fw_duty(0) == 519, "the stream applied");
    old_session = rx.session;
    tick(FALCO_FW_FAILSAFE_MS);
    CHECK(all_shut() && (falco_fw_flags() & FALCO_FLAG_FAILSAFE), "failsafe");
    for (k = 0; k < 20; k++) {
        feed(rec[(k + 10u) % 20u], recn[(k + 10u) % 20u]);
        drain();
        CHECK(all_shut() && rx.result == FALCO_R_STALE_SESSION, "replayed frame %u refused (%u)", k, rx.result);
        tick(30);
    }
    CHECK(falco_fw_flags() & FALCO_FLAG_FAILSAFE, "refused replays do not feed the failsafe timer");
    send_valve_in((uint8_t)old_session, 0, 0, 0, 0);
    drain();
    CHECK(rx.result == FALCO_R_OK && all_shut(), "a shut of any session is accepted");
    send_valve(440, 0, 0, 0);                   /* the live host, told the session by the STATUS */
    CHECK(falco_fw_duty(0) == 440, "the live host is heard");
}

/* Every session but the core's: a non-zero command opens nothing, armed or not. */
static void test_only_the_current_session_opens(void)
{
    unsigned s;
    reset();
    arm();
    for (s = 0; s < 256; s++) {
        if (s == core_session())
            continue;
        send_valve_in((uint8_t)s, 900, 900, 900, 900);
        if (!all_shut() || rx.result != FALCO_R_STALE_SESSION) {
            CHECK(0, "session %u opened a valve or was not refused (%u)", s, rx.result);
            break;
        }
    }
    send_valve_in(core_session(), 900, 900, 900, 900);
    CHECK(falco_fw_duty(1) == 900, "the core's session opens");
    send_valve_in((uint8_t)(core_session() + 1u), 0, 0, 0, 0);
    CHECK(all_shut(), "a shut in another session shuts");
}

static int locked_out(void)
{
    return (falco_fw_flags() & FALCO_FLAG_LOCKED_OUT) != 0;
}

/* Issue 14, finding 3: a 32-bit key with no lockout can be brute-forced over the UART. */
static void test_wrong_keys_lock_arming_out(void)
{
    unsigned k, t, toggles = 0, last;
    uint8_t s;
    reset();
    for (k = 1; k < FALCO_FW_ARM_MAX_WRONG_KEYS; k++) {
        send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ k);
        CHECK(rx.result == FALCO_R_BAD_KEY && !locked_out() && !falco_fw_host_buzzer(), "wrong key %u", k);
    }
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ 0x80000000u);
    CHECK(rx.result == FALCO_R_BAD_KEY && locked_out() && (rx.flags & FALCO_FLAG_LOCKED_OUT),
          "the %uth wrong key in a row locks out, and its STATUS says so", FALCO_FW_ARM_MAX_WRONG_KEYS);
    CHECK(falco_fw_host_buzzer() && (falco_fw_flags() & FALCO_FLAG_BUZZER), "the buzzer sounds at once");
    s = core_session();
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(rx.result == FALCO_R_LOCKED_OUT && !(falco_fw_flags() & (FALCO_FLAG_ARMING | FALCO_FLAG_ARMED))
          && core_session() == s, "the right key is refused during the lockout");
    send_empty(FALCO_T_DISARM);
    CHECK(rx.result == FALCO_R_OK && locked_out(), "DISARM works, and does not end the lockout");
    last = falco_fw_host_buzzer();
    for (t = 1; t < FALCO_FW_ARM_LOCKOUT_MS; t++) {
        falco_fw_tick_1ms();
        if (falco_fw_host_buzzer() != last)
            toggles++;
        last = falco_fw_host_buzzer();
        if (t == FALCO_FW_ARM_LOCKOUT_MS / 2) {
            send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
            CHECK(rx.result == FALCO_R_LOCKED_OUT && !falco_fw_armed(), "right key refused half-way");
            send_key(FALCO_T_ARM, 0u);
            CHECK(rx.result == FALCO_R_LOCKED_OUT, "a key during the lockout is not even compared");
        }
        if (!locked_out()) {
            CHECK(0, "lockout over after %u ms, before %u", t, FALCO_FW_ARM_LOCKOUT_MS);
            break;
        }
        drain();
    }
    CHECK(toggles >= FALCO_FW_ARM_LOCKOUT_MS / FALCO_FW_LOCKOUT_BEEP_MS - 2, "buzzer pattern: %u toggles", toggles);
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(rx.result == FALCO_R_LOCKED_OUT, "still refused at the lockout's last millisecond");
    tick(1);
    CHECK(!locked_out() && !falco_fw_host_buzzer(), "lockout over after exactly %u ms, buzzer off",
          FALCO_FW_ARM_LOCKOUT_MS);
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(rx.result == FALCO_R_OK && (rx.flags & FALCO_FLAG_ARMING), "the right key arms after the lockout");
    tick(FALCO_FW_ARM_WARNING_MS);
    CHECK(falco_fw_armed(), "armed");
}

/* Only consecutive wrong keys count: a right key (not locked out) starts the count again. */
static void test_a_right_key_resets_the_wrong_key_count(void)
{
    unsigned k;
    reset();
    for (k = 1; k < FALCO_FW_ARM_MAX_WRONG_KEYS; k++)
        send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ k);
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    CHECK(rx.result == FALCO_R_OK && !locked_out(), "a right key before the limit arms");
    send_empty(FALCO_T_DISARM);
    for (k = 1; k < FALCO_FW_ARM_MAX_WRONG_KEYS; k++)
        send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ k);
    CHECK(!locked_out(), "the count started again after the right key");
    send_key(FALCO_T_ARM, 0u);
    CHECK(locked_out(), "locked out at %u in a row", FALCO_FW_ARM_MAX_WRONG_KEYS);
}

/* Wrong keys while armed lock out further ARMs and sound the buzzer, but the vehicle
 * stays armed and commanded; DISARM works; arming's own warning is not disturbed. */
static void test_lockout_while_armed_or_arming(void)
{
    unsigned k, t, beeps = 0, last = 0;
    reset();
    arm();
    send_valve(500, 500, 500, 500);
    for (k = 0; k < FALCO_FW_ARM_MAX_WRONG_KEYS; k++)
        send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ (k + 1u));
    CHECK(locked_out() && falco_fw_armed() && falco_fw_duty(0) == 500, "armed and open, now locked out");
    for (t = 0; t < 200; t += 20) {
        send_valve(600, 600, 600, 600);
        tick(20);
    }
    CHECK(falco_fw_duty(1) == 600, "commands still apply");
    send_empty(FALCO_T_DISARM);
    CHECK(!falco_fw_armed() && all_shut(), "DISARM during a lockout");
    /* a lockout that begins during the warning: the warning's own beeping continues */
    reset();
    send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY);
    for (k = 0; k < FALCO_FW_ARM_MAX_WRONG_KEYS; k++)
        send_key(FALCO_T_ARM, FALCO_FW_ARM_KEY ^ (k + 1u));
    for (t = 1; t < FALCO_FW_ARM_WARNING_MS; t++) {
        falco_fw_tick_1ms();
        if (falco_fw_host_buzzer() && !last)
            beeps++;
        last = falco_fw_host_buzzer();
    }
    CHECK(beeps == FALCO_FW_ARM_WARNING_MS / (2 * FALCO_FW_BEEP_MS), "the warning beeped %u times", beeps);
    tick(1);
    CHECK(falco_fw_armed() && locked_out() && falco_fw_host_buzzer(),
          "armed after the warning; then the lockout's pattern");
    drain();
}

static void test_soft_channel_limits(void)
{
    reset();
    arm();
    send_valve(1, 1, 1, 1);
    CHECK(falco_fw_duty(0) == 1 && falco_fw_duty(3) == FALCO_FW_SOFT_MIN, "soft minimum");
    send_valve(0, 0, 0, FALCO_FW_SOFT_FULL);
    CHECK(falco_fw_duty(3) == FALCO_FW_SOFT_FULL, "soft top of range kept");
    send_valve(0, 0, 0, 0);
    CHECK(falco_fw_duty(3) == 0 && falco_fw_host_pwm(3) == 0, "zero is zero");
}

int main(int argc, char **argv)
{
    test_vectors(argc > 1 ? argv[1] : "../../tests/vectors/link_frames.txt");
    test_crc_detection();
    test_boot_and_disarmed();
    test_arming_warning();
    test_failsafe_tick_by_tick();
    test_bad_frames_never_change_a_duty();
    test_telemetry_ping_and_tx_queue();
    test_soft_channel_limits();
    test_a_forged_seq_cannot_lock_out_the_hosts_shut();
    test_disarm_whatever_its_seq();
    test_session_changes();
    test_replay_after_a_failsafe_never_reopens();
    test_only_the_current_session_opens();
    test_wrong_keys_lock_arming_out();
    test_a_right_key_resets_the_wrong_key_count();
    test_lockout_while_armed_or_arming();
    printf("test_core: %d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
