/* The portable core of the FALCO-4 valve controller (docs/firmware.md).
 *
 * Everything that decides what a valve does lives behind this interface and is
 * plain C: the same object code logic runs on the MSP430G2553 (chip/), in the host
 * shared library the simulator loads (host/), in the unit tests and the fuzzer.
 * The core is single-threaded: the chip build calls it only from its main loop
 * (the interrupts just queue bytes and count milliseconds), so it has no locks. */
#ifndef FALCO_FW_H
#define FALCO_FW_H

#include <stddef.h>
#include <stdint.h>

#include "falco_fw_config.h"

#ifdef __cplusplus
extern "C" {
#endif

void     falco_fw_init(void);
void     falco_fw_rx_byte(uint8_t byte);   /* from the UART receive interrupt (via the HAL's queue) */
void     falco_fw_tick_1ms(void);          /* from a 1 kHz timer interrupt (via the HAL's counter) */
uint16_t falco_fw_duty(uint8_t valve);     /* duty applied now, valve 0..3, 0..1023 */
uint8_t  falco_fw_armed(void);
size_t   falco_fw_take_tx(uint8_t *buf, size_t max); /* bytes to transmit */

/* Additions. */
uint8_t  falco_fw_flags(void);             /* FALCO_FLAG_* as in STATUS/TELEMETRY */
void     falco_fw_note_watchdog_reset(void); /* after init, when the reset was the watchdog's */
uint32_t falco_fw_stat(uint8_t which);     /* FALCO_STAT_* counters, for tests and the host */
uint16_t falco_fw_version(void);

enum {
    FALCO_STAT_FRAMES_OK, FALCO_STAT_CRC_ERRORS, FALCO_STAT_LEN_ERRORS, FALCO_STAT_RESYNCS,
    FALCO_STAT_DROPPED_BYTES, FALCO_STAT_REJECTS, FALCO_STAT_TX_DROPPED, FALCO_STAT_UPTIME_MS,
    FALCO_STAT_MS_SINCE_COMMAND, FALCO_STAT_ARM_REMAINING_MS, FALCO_STAT_LAST_RESULT,
    FALCO_STAT_TX_PENDING, FALCO_STAT_SESSION, FALCO_STAT_LOCKOUT_MS,
    FALCO_STAT_WRONG_KEYS, FALCO_STAT_COUNT
};

#ifdef __cplusplus
}
#endif
#endif
