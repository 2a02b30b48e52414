/* Frame codec of the valve link (docs/protocol.md); same algorithm as
 * falco_fsw/drivers/protocol.py, checked against tests/vectors/link_frames.txt. */
#ifndef FALCO_PROTO_H
#define FALCO_PROTO_H

#include <stddef.h>
#include <stdint.h>

#define FALCO_SYNC0 0xA5u
#define FALCO_SYNC1 0x5Au
#define FALCO_OVERHEAD 7u
#define FALCO_MAX_PAYLOAD 32u
#define FALCO_MAX_FRAME (FALCO_OVERHEAD + FALCO_MAX_PAYLOAD)

#define FALCO_T_VALVE 0x01u
#define FALCO_T_ARM 0x02u
#define FALCO_T_DISARM 0x03u
#define FALCO_T_PING 0x04u
#define FALCO_T_STATUS 0x81u
#define FALCO_T_TELEMETRY 0x82u
#define FALCO_T_PONG 0x84u

#define FALCO_LEN_VALVE 9u      /* 4 x u16 duty, u8 session */
#define FALCO_LEN_ARM 4u
#define FALCO_LEN_DISARM 0u
#define FALCO_LEN_PING 4u
#define FALCO_LEN_STATUS 12u
#define FALCO_LEN_TELEMETRY 32u
#define FALCO_LEN_PONG 10u

enum { FALCO_R_OK, FALCO_R_BAD_LENGTH, FALCO_R_BAD_VALUE, FALCO_R_BAD_KEY, FALCO_R_STALE_SEQ,
       FALCO_R_NOT_ARMED, FALCO_R_UNKNOWN_TYPE, FALCO_R_STALE_SESSION, FALCO_R_LOCKED_OUT };

#define FALCO_FLAG_ARMED 0x01u
#define FALCO_FLAG_ARMING 0x02u
#define FALCO_FLAG_FAILSAFE 0x04u
#define FALCO_FLAG_WDT_RESET 0x08u
#define FALCO_FLAG_BUZZER 0x10u
#define FALCO_FLAG_LOCKED_OUT 0x20u

typedef struct {
    uint8_t seq;
    uint8_t type;
    uint8_t len;
    const uint8_t *payload;   /* valid until the next falco_parser_push */
} falco_frame_t;

typedef struct {
    uint8_t buf[FALCO_MAX_FRAME];
    uint8_t n;
    uint8_t hunting;
    uint16_t frames_ok, crc_errors, len_errors, resyncs, dropped_bytes;
} falco_parser_t;

uint16_t falco_crc16(const uint8_t *data, size_t n, uint16_t crc);
void falco_parser_init(falco_parser_t *p);
/* Returns 1 and fills *out when this byte completed a valid frame. */
int falco_parser_push(falco_parser_t *p, uint8_t byte, falco_frame_t *out);
/* Writes LEN+7 bytes to out (room for FALCO_MAX_FRAME); returns the frame length. */
uint8_t falco_frame_encode(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len);

static inline uint16_t falco_get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline uint32_t falco_get32(const uint8_t *p)
{
    return (uint32_t)falco_get16(p) | ((uint32_t)falco_get16(p + 2) << 16);
}
static inline void falco_put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void falco_put32(uint8_t *p, uint32_t v)
{
    falco_put16(p, (uint16_t)v);
    falco_put16(p + 2, (uint16_t)(v >> 16));
}

#endif
