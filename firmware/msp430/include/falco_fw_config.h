/* Firmware constants. The software knows each of them from its configuration
 * (config/falco4.yaml `link:`) and checks them against PONG where they travel. */
#ifndef FALCO_FW_CONFIG_H
#define FALCO_FW_CONFIG_H

#define FALCO_FW_VERSION_MAJOR 1u
#define FALCO_FW_VERSION_MINOR 1u   /* 1.1: session byte in VALVE and STATUS */

/* Buzzer warning between an accepted ARM frame and driving valves. 2015: about 7 s.
 * Mirrored by link.arm_warning_s; reported in PONG. */
#ifndef FALCO_FW_ARM_WARNING_MS
#define FALCO_FW_ARM_WARNING_MS 7000u
#endif

/* 32-bit arm key; mirrored by link.arm_key. Override per vehicle: make ARM_KEY=0x... */
#ifndef FALCO_FW_ARM_KEY
#define FALCO_FW_ARM_KEY 0x464C4B34ul
#endif

/* Brute force of the key over the UART: after this many wrong keys in a row every ARM
 * is refused, the right key too, for FALCO_FW_ARM_LOCKOUT_MS (1 ms ticks; at most
 * 65535), with the buzzer beeping FALCO_FW_LOCKOUT_BEEP_MS on / off (faster than the
 * arming warning, so the two are told apart). 3 guesses a minute: the 2^31 tries of an average
 * search take 1 360 years. Mirrored by falco_fsw/drivers/protocol.py. */
#define FALCO_FW_ARM_MAX_WRONG_KEYS 3u
#define FALCO_FW_ARM_LOCKOUT_MS 60000u
#define FALCO_FW_LOCKOUT_BEEP_MS 100u

/* No valid valve command for this long: every valve shut. */
#define FALCO_FW_FAILSAFE_MS 100u
/* TELEMETRY period. */
#define FALCO_FW_TELEMETRY_MS 100u
/* Buzzer beep half-period during the warning. */
#define FALCO_FW_BEEP_MS 250u

#define FALCO_FW_N_VALVES 4u
#define FALCO_FW_DUTY_MAX 1023u

/* Valve 3 (R4) is the software PWM channel on the 20-pin G2553 (TA0.2 is not bonded
 * out): its edges come from timer interrupts, which cannot make pulses shorter than
 * the interrupt's own duration nor gaps shorter than the worst interrupt latency.
 * The core applies these limits, so what it reports (and what the simulator's valve
 * feels) is what the pin does. docs/firmware.md derives the numbers. */
#define FALCO_FW_SOFT_VALVE 3u
#define FALCO_FW_SOFT_MIN 32u     /* 1..31 -> 32 counts (4 us) */
#define FALCO_FW_SOFT_FULL 984u   /* 985..1023 -> 1023: pin held high */

#define FALCO_FW_TX_QUEUE 64u     /* bytes; power of two */

#endif
