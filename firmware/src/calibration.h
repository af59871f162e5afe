/* calibration.h: the robot's own numbers. Edit this file for your robot (docs/hardware.md,
 * "Calibration"), then rebuild and flash.
 *
 * Pads: each pad's force sensing resistor (FSR) is a voltage divider on an ADC pin (FSR from
 * the 5 V supply to the pin, 10 kOhm from the pin to ground). The ADC gives 10-bit counts
 * 0..1023 against AVcc; CAL_PAD_POINTS points per pad map counts to millinewtons,
 * ascending in counts, linear between points: 0 mN below the first point (no touch), the
 * last point's force above the last. Measure them: known weights on each pad, read the
 * counts with the raw build (make RAW_PADS=1: F frames carry the ADC counts in place of mN,
 * so `proleg pads PORT` shows counts / 1000), or fit the curve of your FSR's datasheet.
 * The numbers below are an FSR 402 on 10 kOhm from its datasheet curve, a starting point
 * only. Only eq. 2's comparison with Theta = 0.5 N reaches the controller: the points near
 * 0.5 N matter most.
 *
 * Servos: joint j's pulse is centre + sign * k * phi (phi in rad), clamped to min..max, all
 * in microseconds; k about 380 us/rad (600 us per 90 degrees), sign +1 or -1 so that a
 * positive phi bends the body concave up (Fig. 2). Check each with `proleg jog PORT J DEG`.
 */
#ifndef PROLEG_CALIBRATION_H
#define PROLEG_CALIBRATION_H

#include <stdint.h>

/** Joints J and pads I of the robot (the paper's: 6 and 7). */
#define CAL_N_JOINTS 6
#define CAL_N_PADS 7
/** Points of each pad's curve. */
#define CAL_PAD_POINTS 9

/** One point of a pad's curve: ADC counts and the force they mean, in mN. */
typedef struct {
    uint16_t adc_counts;
    uint16_t force_mn;
} cal_pad_point;

/** One servo: its pulse in microseconds at phi = 0, its gain and sign, its limits. */
typedef struct {
    uint16_t centre_us;
    int8_t sign;
    uint16_t gain_us_per_rad;
    uint16_t min_us;
    uint16_t max_us;
} cal_servo;

/* The tables, in calibration.c (in flash on AVR: read them through the functions below). */
extern const cal_pad_point cal_pads[CAL_N_PADS][CAL_PAD_POINTS];
extern const cal_servo cal_servos[CAL_N_JOINTS];

/** A pad's force in mN for an ADC reading (the pad's curve of cal_pads). */
uint16_t cal_pad_force_mn(uint8_t pad, uint16_t adc_counts);

/** Servo j's pulse in half microseconds (Timer1's ticks at 16 MHz / 8) for a target in urad:
 * 2 centre + sign * round(2 k urad / 1e6) (rounded half away from zero), clamped to
 * 2 min .. 2 max. */
uint16_t cal_servo_pulse_half_us(uint8_t joint, int32_t target_urad);

#endif /* PROLEG_CALIBRATION_H */
