/* The valve controller's logic: arming, failsafe, duties, telemetry (docs/firmware.md). */
#include "falco_fw.h"

#include "falco_string.h"

#include "falco_hal.h"
#include "falco_proto.h"

enum { ST_DISARMED, ST_ARMING, ST_ARMED };

static falco_parser_t parser;
static uint8_t state;
static uint8_t failsafe;
static uint8_t wdt_reset;
static uint8_t buzzer_on;
static uint8_t last_seq, have_seq;
static uint8_t session;
static uint8_t wrong_keys;
static uint16_t lockout_ms;
static uint8_t tx_seq;
static uint8_t last_result;
static uint16_t duty[FALCO_FW_N_VALVES];
static uint16_t ms_since_cmd;
static uint16_t arm_remaining;
static uint16_t beep_ms;
static uint16_t telem_timer;
static uint16_t rejects, tx_dropped;
static uint32_t uptime_ms;
static uint8_t txq[FALCO_FW_TX_QUEUE];
static uint8_t tx_head, tx_tail;          /* free-running; index with & (size - 1) */

#define TXQ_MASK (FALCO_FW_TX_QUEUE - 1u)

static void set_duty(uint8_t v, uint16_t d)
{
    if (v == FALCO_FW_SOFT_VALVE && d) {
        if (d < FALCO_FW_SOFT_MIN)
            d = FALCO_FW_SOFT_MIN;
        else if (d > FALCO_FW_SOFT_FULL)
            d = FALCO_FW_DUTY_MAX;
    }
    if (duty[v] != d) {
        duty[v] = d;
        hal_pwm_set(v, d);
    }
}

static void shut_all(void)
{
    uint8_t v;
    for (v = 0; v < FALCO_FW_N_VALVES; v++)
        set_duty(v, 0);
}

/* A VALVE frame names the session it was sent in; one from before the last ARM, failsafe
 * or DISARM cannot drive a valve. +1 at a failsafe or DISARM: within one arming no
 * session number comes back before 256 changes. At ARM the low bits of the uptime are
 * added too, so that the numbers of one boot (and of an earlier arming) are not those
 * of the next: the operator's ARM comes at an unpredictable millisecond. */
static void new_session(uint8_t mix)
{
    session = (uint8_t)(session + 1u + (mix & 0x7Fu));
}

static void set_buzzer(uint8_t on)
{
    if (buzzer_on != on) {
        buzzer_on = on;
        hal_buzzer(on);
    }
}

uint8_t falco_fw_flags(void)
{
    return (uint8_t)((state == ST_ARMED ? FALCO_FLAG_ARMED : 0u) | (state == ST_ARMING ? FALCO_FLAG_ARMING : 0u)
                     | (failsafe ? FALCO_FLAG_FAILSAFE : 0u) | (wdt_reset ? FALCO_FLAG_WDT_RESET : 0u)
                     | (buzzer_on ? FALCO_FLAG_BUZZER : 0u) | (lockout_ms ? FALCO_FLAG_LOCKED_OUT : 0u));
}

/* A whole frame or nothing: the host's decoder must never see half a frame. */
static void send(uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t frame[FALCO_MAX_FRAME];
    uint8_t n = falco_frame_encode(frame, tx_seq, type, payload, len);
    uint8_t i;
    if ((uint8_t)(FALCO_FW_TX_QUEUE - (uint8_t)(tx_head - tx_tail)) < n) {
        tx_dropped++;
        return;
    }
    tx_seq++;
    for (i = 0; i < n; i++)
        txq[(uint8_t)(tx_head++) & TXQ_MASK] = frame[i];
}

static void put_duties(uint8_t *p)
{
    uint8_t v;
    for (v = 0; v < FALCO_FW_N_VALVES; v++)
        falco_put16(p + 2u * v, duty[v]);
}

static void send_status(uint8_t result, uint8_t seq)
{
    uint8_t p[FALCO_LEN_STATUS];
    last_result = result;
    if (result != FALCO_R_OK && result != FALCO_R_NOT_ARMED)
        rejects++;
    p[0] = falco_fw_flags();
    p[1] = result;
    p[2] = seq;
    put_duties(p + 3);
    p[11] = session;
    send(FALCO_T_STATUS, p, sizeof p);
}

static void send_telemetry(void)
{
    uint8_t p[FALCO_LEN_TELEMETRY];
    p[0] = falco_fw_flags();
    p[1] = last_seq;
    put_duties(p + 2);
    falco_put16(p + 10, parser.frames_ok);
    falco_put16(p + 12, parser.crc_errors);
    falco_put16(p + 14, parser.resyncs);
    falco_put16(p + 16, rejects);
    falco_put16(p + 18, hal_adc_latest(0));
    falco_put16(p + 20, hal_adc_latest(1));
    falco_put16(p + 22, falco_fw_version());
    falco_put32(p + 24, uptime_ms);
    falco_put16(p + 28, arm_remaining);
    falco_put16(p + 30, tx_dropped);
    send(FALCO_T_TELEMETRY, p, sizeof p);
}

static uint8_t valve_command(const falco_frame_t *f)
{
    uint16_t d[FALCO_FW_N_VALVES];
    uint16_t any = 0;
    uint8_t v;
    if (f->len != FALCO_LEN_VALVE)
        return FALCO_R_BAD_LENGTH;
    for (v = 0; v < FALCO_FW_N_VALVES; v++) {
        d[v] = falco_get16(f->payload + 2u * v);
        if (d[v] > FALCO_FW_DUTY_MAX)
            return FALCO_R_BAD_VALUE;     /* the whole frame is refused */
        any |= d[v];
    }
    /* A frame of an earlier session was sent before the last ARM, failsafe or DISARM:
     * replayed, it must not bring its duty back. Within the session, duplicates never
     * count; an old frame only while a command stream is live, so a restarted host (seq
     * from 0) is heard once the failsafe has shut the valves.
     * A shut is exempt from both: replayed or not it can only close valves, and one
     * forged frame far ahead in sequence must not make the host's own shuts look old.
     * Accepting it moves the window to its seq, so the host's commands after it are heard. */
    if (any && f->payload[8] != session)
        return FALCO_R_STALE_SESSION;
    if (any && have_seq && (f->seq == last_seq
                            || (state == ST_ARMED && !failsafe && (uint8_t)(f->seq - last_seq) >= 128u)))
        return FALCO_R_STALE_SEQ;
    last_seq = f->seq;
    have_seq = 1;
    ms_since_cmd = 0;
    failsafe = 0;
    if (state != ST_ARMED)
        return FALCO_R_NOT_ARMED;        /* a heartbeat: duties stay 0 */
    for (v = 0; v < FALCO_FW_N_VALVES; v++)
        set_duty(v, d[v]);
    return FALCO_R_OK;
}

/* The key is not even compared during a lockout, and a try then does not extend it: the
 * lockout ends at a time the operator can know, whatever an attacker keeps sending. */
static uint8_t arm_command(const falco_frame_t *f)
{
    if (f->len != FALCO_LEN_ARM)
        return FALCO_R_BAD_LENGTH;
    if (lockout_ms)
        return FALCO_R_LOCKED_OUT;
    if (falco_get32(f->payload) != (uint32_t)FALCO_FW_ARM_KEY) {
        if (++wrong_keys >= FALCO_FW_ARM_MAX_WRONG_KEYS) {
            wrong_keys = 0;
            lockout_ms = FALCO_FW_ARM_LOCKOUT_MS;
            if (state != ST_ARMING) {        /* the arming warning keeps its own pattern */
                beep_ms = 0;
                set_buzzer(1);
            }
        }
        return FALCO_R_BAD_KEY;
    }
    wrong_keys = 0;
    if (state == ST_DISARMED) {
        state = ST_ARMING;
        new_session((uint8_t)uptime_ms);
        arm_remaining = FALCO_FW_ARM_WARNING_MS;
        beep_ms = 0;
        set_buzzer(1);
        if (!arm_remaining) {
            state = ST_ARMED;
            set_buzzer(0);
        }
    }
    return FALCO_R_OK;
}

static void handle(const falco_frame_t *f)
{
    uint8_t r;
    switch (f->type) {
    case FALCO_T_VALVE:
        r = valve_command(f);
        break;
    case FALCO_T_ARM:
        r = arm_command(f);
        break;
    case FALCO_T_DISARM:
        if (f->len != FALCO_LEN_DISARM)
            r = FALCO_R_BAD_LENGTH;
        else {
            state = ST_DISARMED;
            arm_remaining = 0;
            new_session(0);
            shut_all();
            set_buzzer(0);
            r = FALCO_R_OK;
        }
        break;
    case FALCO_T_PING:
        if (f->len == FALCO_LEN_PING) {
            uint8_t p[FALCO_LEN_PONG];
            memcpy(p, f->payload, 4);
            falco_put16(p + 4, falco_fw_version());
            falco_put16(p + 6, FALCO_FW_ARM_WARNING_MS);
            falco_put16(p + 8, FALCO_FW_FAILSAFE_MS);
            send(FALCO_T_PONG, p, sizeof p);
            return;
        }
        r = FALCO_R_BAD_LENGTH;
        break;
    default:
        r = FALCO_R_UNKNOWN_TYPE;
        break;
    }
    send_status(r, f->seq);
}

void falco_fw_init(void)
{
    falco_parser_init(&parser);
    state = ST_DISARMED;
    failsafe = 1;                        /* no command yet */
    wdt_reset = 0;
    last_seq = 0;
    have_seq = 0;
    session = 0;
    wrong_keys = 0;
    lockout_ms = 0;
    tx_seq = 0;
    last_result = FALCO_R_OK;
    ms_since_cmd = FALCO_FW_FAILSAFE_MS;
    arm_remaining = 0;
    beep_ms = 0;
    telem_timer = 0;
    rejects = 0;
    tx_dropped = 0;
    uptime_ms = 0;
    tx_head = tx_tail = 0;
    /* Drive the hardware to the boot state explicitly, whatever it was. */
    memset(duty, 0, sizeof duty);
    {
        uint8_t v;
        for (v = 0; v < FALCO_FW_N_VALVES; v++)
            hal_pwm_set(v, 0);
    }
    buzzer_on = 0;
    hal_buzzer(0);
}

void falco_fw_note_watchdog_reset(void)
{
    wdt_reset = 1;
}

void falco_fw_rx_byte(uint8_t byte)
{
    falco_frame_t f;
    if (falco_parser_push(&parser, byte, &f))
        handle(&f);
}

void falco_fw_tick_1ms(void)
{
    uptime_ms++;
    if (ms_since_cmd < 0xFFFFu)
        ms_since_cmd++;
    /* 100 ticks after the last valid command: the command came between two ticks, so
     * the valves shut 99..100 ms after its last byte. */
    if (ms_since_cmd >= FALCO_FW_FAILSAFE_MS && !failsafe) {
        failsafe = 1;
        new_session(0);
        shut_all();
    }
    if (lockout_ms)
        lockout_ms--;
    if (state == ST_ARMING && --arm_remaining == 0) {
        state = ST_ARMED;
        beep_ms = 0;
        set_buzzer(lockout_ms != 0);
    } else if (state == ST_ARMING || lockout_ms) {
        /* The warning's pattern wins over the lockout's. No divide: the G2553 has none. */
        if (++beep_ms >= (state == ST_ARMING ? FALCO_FW_BEEP_MS : FALCO_FW_LOCKOUT_BEEP_MS)) {
            beep_ms = 0;
            set_buzzer((uint8_t)!buzzer_on);
        }
    } else {
        set_buzzer(0);
    }
    if (++telem_timer >= FALCO_FW_TELEMETRY_MS) {
        telem_timer = 0;
        send_telemetry();
    }
}

uint16_t falco_fw_duty(uint8_t valve)
{
    return valve < FALCO_FW_N_VALVES ? duty[valve] : 0u;
}

uint8_t falco_fw_armed(void)
{
    return state == ST_ARMED;
}

size_t falco_fw_take_tx(uint8_t *buf, size_t max)
{
    size_t n = 0;
    while (n < max && tx_tail != tx_head)
        buf[n++] = txq[(uint8_t)(tx_tail++) & TXQ_MASK];
    return n;
}

uint16_t falco_fw_version(void)
{
    return (uint16_t)((FALCO_FW_VERSION_MAJOR << 8) | FALCO_FW_VERSION_MINOR);
}

uint32_t falco_fw_stat(uint8_t which)
{
    switch (which) {
    case FALCO_STAT_FRAMES_OK: return parser.frames_ok;
    case FALCO_STAT_CRC_ERRORS: return parser.crc_errors;
    case FALCO_STAT_LEN_ERRORS: return parser.len_errors;
    case FALCO_STAT_RESYNCS: return parser.resyncs;
    case FALCO_STAT_DROPPED_BYTES: return parser.dropped_bytes;
    case FALCO_STAT_REJECTS: return rejects;
    case FALCO_STAT_TX_DROPPED: return tx_dropped;
    case FALCO_STAT_UPTIME_MS: return uptime_ms;
    case FALCO_STAT_MS_SINCE_COMMAND: return ms_since_cmd;
    case FALCO_STAT_ARM_REMAINING_MS: return arm_remaining;
    case FALCO_STAT_LAST_RESULT: return last_result;
    case FALCO_STAT_TX_PENDING: return (uint8_t)(tx_head - tx_tail);
    case FALCO_STAT_SESSION: return session;
    case FALCO_STAT_LOCKOUT_MS: return lockout_ms;
    case FALCO_STAT_WRONG_KEYS: return wrong_keys;
    default: return 0;
    }
}
