/* test_pl1.c: unit tests of the portable core (pl1.c, calibration.c) on the host.
 * `make host-test`; exit status 0 when every check holds, else the failures are listed. */
#include <stdio.h>
#include <string.h>

#include "calibration.h"
#include "fake_board.h"

static int failures;

#define CHECK(condition)                                                                   \
    do {                                                                                   \
        if (!(condition)) {                                                                \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #condition);                    \
            ++failures;                                                                    \
        }                                                                                  \
    } while (0)

static fake_board fake;
static pl1_board board = {6u, 7u, fake_time_ms, fake_read_forces_mn, fake_apply_targets_urad,
                          &fake};

static int answers(pl1_robot *robot, const char *line, const char *expected)
{
    char reply[PL1_MAX_FRAME_BYTES + 1];
    const size_t n = pl1_answer(robot, &board, line, strlen(line), reply);
    reply[n] = '\0';
    if (strcmp(reply, expected) != 0) {
        printf("  %s  answered %s  expected %s", line, reply, expected);
        return 0;
    }
    return 1;
}

int main(void)
{
    pl1_robot robot;
    CHECK(pl1_crc16("123456789", 9u) == 0x29B1u);
    /* docs/hardware.md's drive of one step, the robot at rest */
    const uint16_t rest[7] = {1501, 1632, 1560, 1583, 1560, 1632, 1501};
    memcpy(fake.force_mn, rest, sizeof rest);
    fake.time_ms = 0u;
    pl1_init(&robot, &board);
    CHECK(fake.applied == 1u && robot.holding_targets == 0u);
    CHECK(answers(&robot, "$PL1,0,H*EB8B\n", "$PL1,0,I,6,7*F149\n"));
    CHECK(answers(&robot, "$PL1,1,Q*5FA3\n", "$PL1,1,F,0,1501,1632,1560,1583,1560,1632,1501*5B20\n"));
    fake.time_ms = 50u;
    CHECK(answers(&robot, "$PL1,2,T,248738,-246363,-57887,335657,-393121,221489*0E2A\n",
                  "$PL1,2,A,50*D001\n"));
    CHECK(fake.applied_urad[0] == 248738 && fake.applied_urad[5] == 221489);
    CHECK(robot.holding_targets == 1u);
    /* the watchdog: quiet for 499 ms holds the targets, 500 ms straightens the robot */
    fake.time_ms = 50u + 499u;
    CHECK(pl1_watchdog(&robot, &board) == 0 && fake.applied_urad[0] == 248738);
    fake.time_ms = 50u + 500u;
    CHECK(pl1_watchdog(&robot, &board) == 1);
    CHECK(fake.applied_urad[0] == 0 && fake.applied_urad[5] == 0 && robot.watchdog_trips == 1u);
    CHECK(pl1_watchdog(&robot, &board) == 0 && robot.watchdog_trips == 1u); /* once */
    /* Q frames do not feed the watchdog; T does, across the clock's wrap */
    fake.time_ms = 0xFFFFFF00u;
    CHECK(answers(&robot, "$PL1,2,T,248738,-246363,-57887,335657,-393121,221489*0E2A\n",
                  "$PL1,2,A,4294967040*415E\n"));
    fake.time_ms = 0xFFFFFF00u + 300u; /* wrapped past 0 */
    CHECK(answers(&robot, "$PL1,1,Q*5FA3\n",
                  "$PL1,1,F,44,1501,1632,1560,1583,1560,1632,1501*4338\n"));
    CHECK(pl1_watchdog(&robot, &board) == 0);
    fake.time_ms = 0xFFFFFF00u + 500u;
    CHECK(pl1_watchdog(&robot, &board) == 1 && robot.watchdog_trips == 2u);
    /* S: the safe posture, acknowledged; the watchdog has nothing left to do */
    fake.time_ms = 100u;
    CHECK(answers(&robot, "$PL1,3,S*1181\n", "$PL1,3,A,100*988F\n"));
    fake.time_ms = 100000u;
    CHECK(pl1_watchdog(&robot, &board) == 0);
    /* refusals: checksum (seq 0), malformed, a robot's kind (its seq), fields, the pads */
    const unsigned applied = fake.applied;
    CHECK(answers(&robot, "$PL1,1,Q*5FA4\n", "$PL1,0,E,1*CB03\n"));
    CHECK(answers(&robot, "$PL2,1,Q*B171\n", "$PL1,0,E,2*FB60\n"));
    CHECK(answers(&robot, "PL1,1,Q*5FA3\n", "$PL1,0,E,2*FB60\n"));
    CHECK(answers(&robot, "$PL1,7,A,5*3093\n", "$PL1,7,E,3*8C95\n"));
    CHECK(answers(&robot, "$PL1,4,T,1,2,3*711C\n", "$PL1,4,E,4*12A0\n"));
    CHECK(applied == fake.applied); /* nothing moved */
    fake.pads_fail = 1;
    CHECK(answers(&robot, "$PL1,1,Q*5FA3\n", "$PL1,1,E,5*21D6\n"));
    fake.pads_fail = 0;
    {
        char reply[PL1_MAX_FRAME_BYTES + 1];
        const size_t n = pl1_refuse_overlong(&robot, reply);
        reply[n] = '\0';
        CHECK(strcmp(reply, "$PL1,0,E,2*FB60\n") == 0);
    }
    /* formatting at the limits */
    {
        char out[16];
        out[pl1_format_int(out, -2147483647 - 1)] = '\0';
        CHECK(strcmp(out, "-2147483648") == 0);
        out[pl1_format_uint(out, 4294967295u)] = '\0';
        CHECK(strcmp(out, "4294967295") == 0);
        out[pl1_format_int(out, 0)] = '\0';
        CHECK(strcmp(out, "0") == 0);
    }
    /* pads: below the first point no touch, the points themselves, between, beyond */
    CHECK(cal_pad_force_mn(0, 0) == 0u && cal_pad_force_mn(0, 20) == 0u);
    CHECK(cal_pad_force_mn(0, 120) == 500u && cal_pad_force_mn(3, 200) == 1000u);
    CHECK(cal_pad_force_mn(0, 160) == 750u); /* half way from 120 (500 mN) to 200 (1000 mN) */
    CHECK(cal_pad_force_mn(6, 1023) == 50000u);
    /* servos: 2 (1500 us + sign 382 us/rad phi), half microseconds, rounded, clamped */
    CHECK(cal_servo_pulse_half_us(0, 0) == 3000u);
    CHECK(cal_servo_pulse_half_us(0, 1000000) == 3000u + 764u);
    CHECK(cal_servo_pulse_half_us(1, 1000000) == 3000u - 764u); /* the mirrored servo */
    CHECK(cal_servo_pulse_half_us(0, 654) == 3000u);             /* 0.4997 half us */
    CHECK(cal_servo_pulse_half_us(0, 655) == 3001u);             /* 0.50042 half us */
    CHECK(cal_servo_pulse_half_us(0, -655) == 2999u);
    CHECK(cal_servo_pulse_half_us(0, 1570796) == 4200u); /* 2100 us: the servo's limit */
    CHECK(cal_servo_pulse_half_us(0, -1570796) == 1800u);
    if (failures) {
        printf("%d checks failed\n", failures);
        return 1;
    }
    printf("test_pl1: every check passed\n");
    return 0;
}
