/* pl1.h: the robot's side of the wire protocol PL1 (src/proleg/robot/wire_protocol.py),
 * in portable C99: no allocation, no stdio, no global state. It builds for the host (gcc,
 * tested there) and for a microcontroller (avr-gcc for the ATmega328P).
 *
 * One host line in, one reply line out, as RobotServer.answer (robot/wire_server.py):
 *
 *     H -> I (n_joints, n_pads)      Q -> F (time_ms, force_mn x I)
 *     T -> A (time_ms)               S -> A (time_ms)
 *     a line it cannot use -> E (code), and nothing moves
 *
 * plus the firmware's own watchdog: no T or S frame for PL1_WATCHDOG_MS (0.5 s, 10 control
 * periods) and every joint goes to 0 rad (the safe posture) by itself.
 */
#ifndef PL1_H
#define PL1_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** The longest frame, its line end included (MAX_FRAME_BYTES). */
#define PL1_MAX_FRAME_BYTES 256
/** The most joints or pads (MAX_CHANNELS). */
#define PL1_MAX_CHANNELS 16
/** Field limits (MAX_FORCE_MN, MAX_TARGET_URAD). */
#define PL1_MAX_FORCE_MN 65535L
#define PL1_MAX_TARGET_URAD 1570796L
/** The watchdog: no T or S frame for this long and the robot straightens itself. */
#define PL1_WATCHDOG_MS 500u

/** E's codes (ERROR_CODES). */
enum pl1_error_code {
    PL1_E_CHECKSUM = 1,
    PL1_E_MALFORMED = 2,
    PL1_E_UNKNOWN_KIND = 3,
    PL1_E_RANGE = 4,
    PL1_E_ROBOT = 5
};

/** What the protocol needs of the board: its shape, its clock, its pads and servos. */
typedef struct {
    /** J joints and I pads, 1..PL1_MAX_CHANNELS each. */
    uint8_t n_joints;
    uint8_t n_pads;
    /** The board's clock in milliseconds (it wraps at 2^32). */
    uint32_t (*time_ms)(void *context);
    /** Pad forces now, mN, pad 1 first; 0 on success, else the answer is E 5. */
    int (*read_forces_mn)(void *context, uint16_t force_mn[]);
    /** Apply joint targets in µrad, joint 1 first (all zero: the safe posture). */
    void (*apply_targets_urad)(void *context, const int32_t target_urad[]);
    /** Passed to the three functions. */
    void *context;
} pl1_board;

/** The robot's protocol state: the watchdog and the frames answered. */
typedef struct {
    /** The time of the last T or S frame applied (or of the start). */
    uint32_t last_command_ms;
    /** 1 while the joints hold the host's targets, 0 once in the safe posture. */
    uint8_t holding_targets;
    /** Times the watchdog sent the robot to the safe posture. */
    uint16_t watchdog_trips;
    /** Host frames answered with I, F or A, and with E. */
    uint16_t answered;
    uint16_t refused;
} pl1_robot;

/** CRC-16/CCITT-FALSE (0x1021, init 0xFFFF, no reflection, no final XOR), bit by bit. */
uint16_t pl1_crc16(const char *data, size_t length);

/** Start: the safe posture applied, the watchdog's clock at now. */
void pl1_init(pl1_robot *robot, const pl1_board *board);

/**
 * The reply to one host line (its bytes up to and including '\n'; a '\r' before it is
 * accepted). Writes the reply line, '\n' included, to reply (at least PL1_MAX_FRAME_BYTES
 * bytes) and returns its length. Exactly RobotServer.answer's reply.
 */
size_t pl1_answer(pl1_robot *robot, const pl1_board *board, const char *line, size_t length,
                  char *reply);

/** The E reply of a line longer than PL1_MAX_FRAME_BYTES (seq 0, code 2); its length. */
size_t pl1_refuse_overlong(pl1_robot *robot, char *reply);

/**
 * Call often (every millisecond, or from the main loop): after PL1_WATCHDOG_MS without a T
 * or S frame, apply the safe posture. Returns 1 when it did so now, else 0.
 */
int pl1_watchdog(pl1_robot *robot, const pl1_board *board);

/** Encode the frame $PL1,<seq>,<kind>[,<field>...]*<CRC>\n into out; its length. */
size_t pl1_encode(char *out, uint16_t seq, char kind, const int32_t fields[], uint8_t n_fields,
                  const uint32_t *first_unsigned);

/** Format v as decimal into out (no terminator); the count of characters. */
size_t pl1_format_int(char *out, int32_t v);
size_t pl1_format_uint(char *out, uint32_t v);

#ifdef __cplusplus
}
#endif

#endif /* PL1_H */
