/* pl1_answer.c: pl1_answer on standard input, one reply line per input line on standard
 * output, for tests/test_firmware.py's comparison with RobotServer.answer. The board: 6
 * joints, 7 pads of forces 1501 1632 1560 1583 1560 1632 1501 mN, the clock at 1234 ms;
 * each target applied goes to standard error as "applied <urad x 6>". A line longer than a
 * frame is refused as the firmware's main loop does (one E, to its line end). */
#include <stdio.h>

#include "fake_board.h"

int main(void)
{
    fake_board fake = {1234u, {1501, 1632, 1560, 1583, 1560, 1632, 1501}, 0, {0}, 0u};
    const pl1_board board = {6u, 7u, fake_time_ms, fake_read_forces_mn,
                             fake_apply_targets_urad, &fake};
    pl1_robot robot;
    pl1_init(&robot, &board);
    char line[PL1_MAX_FRAME_BYTES];
    char reply[PL1_MAX_FRAME_BYTES];
    size_t length = 0u;
    int discarding = 0;
    int c;
    while ((c = getchar()) != EOF) {
        if (discarding) {
            discarding = c != '\n';
            continue;
        }
        if (length == PL1_MAX_FRAME_BYTES) {
            fwrite(reply, 1u, pl1_refuse_overlong(&robot, reply), stdout);
            length = 0u;
            discarding = c != '\n';
            continue;
        }
        line[length++] = (char)c;
        if (c == '\n') {
            const unsigned before = fake.applied;
            fwrite(reply, 1u, pl1_answer(&robot, &board, line, length, reply), stdout);
            if (fake.applied != before) {
                fprintf(stderr, "applied");
                for (int j = 0; j < 6; ++j) {
                    fprintf(stderr, " %ld", (long)fake.applied_urad[j]);
                }
                fprintf(stderr, "\n");
            }
            length = 0u;
        }
    }
    return 0;
}
