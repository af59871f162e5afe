/* fake_board.h: a board on the host for the tests: a settable clock, fixed pad forces and
 * the last targets applied. */
#ifndef FAKE_BOARD_H
#define FAKE_BOARD_H

#include "pl1.h"

typedef struct {
    uint32_t time_ms;
    uint16_t force_mn[PL1_MAX_CHANNELS];
    int pads_fail;
    int32_t applied_urad[PL1_MAX_CHANNELS];
    unsigned applied;
} fake_board;

static uint32_t fake_time_ms(void *context)
{
    return ((fake_board *)context)->time_ms;
}

static int fake_read_forces_mn(void *context, uint16_t force_mn[])
{
    fake_board *fake = (fake_board *)context;
    for (int i = 0; i < PL1_MAX_CHANNELS; ++i) {
        force_mn[i] = fake->force_mn[i];
    }
    return fake->pads_fail;
}

static void fake_apply_targets_urad(void *context, const int32_t target_urad[])
{
    fake_board *fake = (fake_board *)context;
    for (int j = 0; j < PL1_MAX_CHANNELS; ++j) {
        fake->applied_urad[j] = j < 6 ? target_urad[j] : 0;
    }
    fake->applied++;
}

#endif
