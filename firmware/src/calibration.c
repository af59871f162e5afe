/* calibration.c: the tables of calibration.h (edit them for your robot) and their use. */
#include "calibration.h"

#include <string.h>

#ifdef __AVR__
/* on AVR the tables stay in flash (PROGMEM) and are read with memcpy_P */
#include <avr/pgmspace.h>
#define CAL_ROM PROGMEM
#define CAL_COPY memcpy_P
#else
#define CAL_ROM
#define CAL_COPY memcpy
#endif

/* An FSR 402 on a 10 kOhm divider at 5 V (datasheet curve), the same for every pad:
 * replace each row by the pad's own measurement. */
#define CAL_FSR402                                                                         \
    {                                                                                      \
        {20, 0}, {60, 200}, {120, 500}, {200, 1000}, {330, 2000}, {520, 5000},            \
            {700, 10000}, {860, 20000}, {1000, 50000}                                       \
    }
const cal_pad_point cal_pads[CAL_N_PADS][CAL_PAD_POINTS] CAL_ROM = {
    CAL_FSR402, CAL_FSR402, CAL_FSR402, CAL_FSR402, CAL_FSR402, CAL_FSR402, CAL_FSR402,
};

/* Joint 1 (behind the head) first. The signs alternate because the servos are mounted
 * mirrored, every other one (an example: set yours with proleg jog). */
const cal_servo cal_servos[CAL_N_JOINTS] CAL_ROM = {
    {1500, 1, 382, 900, 2100}, {1500, -1, 382, 900, 2100}, {1500, 1, 382, 900, 2100},
    {1500, -1, 382, 900, 2100}, {1500, 1, 382, 900, 2100}, {1500, -1, 382, 900, 2100},
};

uint16_t cal_pad_force_mn(uint8_t pad, uint16_t adc_counts)
{
    cal_pad_point curve[CAL_PAD_POINTS];
    CAL_COPY(curve, cal_pads[pad], sizeof curve);
    if (adc_counts <= curve[0].adc_counts) {
        return 0u;
    }
    for (uint8_t k = 1; k < CAL_PAD_POINTS; ++k) {
        if (adc_counts <= curve[k].adc_counts) {
            const int32_t a0 = curve[k - 1u].adc_counts, a1 = curve[k].adc_counts;
            const int32_t f0 = curve[k - 1u].force_mn, f1 = curve[k].force_mn;
            /* linear between the points, rounded down (integers: the same on every target) */
            return (uint16_t)(f0 + ((int32_t)adc_counts - a0) * (f1 - f0) / (a1 - a0));
        }
    }
    return curve[CAL_PAD_POINTS - 1u].force_mn;
}

uint16_t cal_servo_pulse_half_us(uint8_t joint, int32_t target_urad)
{
    cal_servo copy;
    CAL_COPY(&copy, &cal_servos[joint], sizeof copy);
    const cal_servo *servo = &copy;
    /* 2 k urad, in half microseconds x 1e6; rounded half away from zero */
    const int64_t scaled = (int64_t)target_urad * (int64_t)servo->gain_us_per_rad * 2;
    const int64_t offset = (scaled >= 0 ? scaled + 500000 : scaled - 500000) / 1000000;
    int32_t half_us = 2 * (int32_t)servo->centre_us + (int32_t)servo->sign * (int32_t)offset;
    if (half_us < 2 * (int32_t)servo->min_us) {
        half_us = 2 * (int32_t)servo->min_us;
    } else if (half_us > 2 * (int32_t)servo->max_us) {
        half_us = 2 * (int32_t)servo->max_us;
    }
    return (uint16_t)half_us;
}
