/* main.c: the firmware of an ATmega328P robot (Arduino Nano/Uno pins), avr-libc only.
 *
 * Two modes, one source (docs/hardware.md, "Firmware"):
 *   - PL1 (default build, proleg-pl1.elf): the robot's side of the wire protocol for
 *     `proleg drive`, with the 0.5 s watchdog (pl1.c);
 *   - standalone (make standalone, proleg-standalone.elf, -DPROLEG_STANDALONE): the exported
 *     controller (proleg_controller.c) runs on the board every 50 ms; a log line per step
 *     goes out on the UART.
 *
 * Pins: UART on PD0/PD1 (115200 8N1); servo j (joint j, 1 behind the head) on PD(j + 1),
 * Arduino D2..D7, 50 Hz; pad i (1 under the head) on ADC(i - 1), Arduino A0..A6 (A6 is on
 * the Nano's and the 32-pin packages only). Timers: Timer1 times the servo pulses (0.5 us
 * ticks), Timer2 the 1 ms clock.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <stdint.h>
#include <util/atomic.h>

#include "calibration.h"
#include "pl1.h"

#ifndef F_CPU
#error "F_CPU must be defined (the Makefile: 16000000)"
#endif
#define BAUD_DIVISOR ((F_CPU / 8ul + 115200ul / 2ul) / 115200ul - 1ul) /* U2X: 16 at 16 MHz */
#define SERVO_FRAME_HALF_US 40000u                                  /* 20 ms: 50 Hz */
#define SERVO_PINS_MASK 0xFCu                                       /* PD2..PD7 */
#define ADC_TIMEOUT_LOOPS 20000u

#if CAL_N_JOINTS > 6
#error "this board drives at most 6 servos (PD2..PD7)"
#endif

/* -- the 1 ms clock (Timer2, CTC, 16 MHz / 64 / 250) ------------------------------------- */
static volatile uint32_t clock_ms;

ISR(TIMER2_COMPA_vect, ISR_NOBLOCK) /* NOBLOCK: the servo pulses' interrupt comes first */
{
    clock_ms++;
}

static uint32_t now_ms(void)
{
    uint32_t now;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { now = clock_ms; }
    return now;
}

/* -- servos: one pulse after the other on PD2..PD7, a 20 ms frame (Timer1, CTC) ----------- */
static volatile uint16_t servo_half_us[CAL_N_JOINTS]; /* written by the main loop */
static uint16_t frame_half_us[CAL_N_JOINTS];         /* the ISR's copy for this frame */
static uint8_t servo_slot;
static uint8_t servo_next_port;

ISR(TIMER1_COMPA_vect)
{
    PORTD = servo_next_port; /* first: both edges of a pin as soon as can be */
    /* how late this edge is beyond this interrupt's own delay (the least seen): another
     * interrupt held it up. The next edge is that much later too, so that each pulse keeps
     * its width to the tick (0.5 us) */
    static uint16_t own_delay_ticks = 0xFFFFu;
    uint16_t late_ticks = TCNT1;
    if (late_ticks < own_delay_ticks) {
        own_delay_ticks = late_ticks;
    }
    late_ticks = (uint16_t)(late_ticks - own_delay_ticks);
    const uint8_t slot = servo_slot; /* the slot that begins now */
    const uint8_t keep = (uint8_t)(servo_next_port & (uint8_t)~SERVO_PINS_MASK);
    if (slot == 0u) { /* a frame begins: it takes the pulses commanded last */
        for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
            frame_half_us[j] = servo_half_us[j];
        }
    }
    if (slot < CAL_N_JOINTS) { /* pulse `slot` has begun: it lasts frame_half_us[slot] */
        OCR1A = (uint16_t)(late_ticks + frame_half_us[slot] - 1u);
        servo_next_port = slot + 1u < CAL_N_JOINTS
                              ? (uint8_t)(keep | (uint8_t)(0x04u << (slot + 1u)))
                              : keep;
        servo_slot = (uint8_t)(slot + 1u);
    } else { /* every pin low: rest until the frame's 20 ms are over */
        uint16_t used = 0u;
        for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
            used = (uint16_t)(used + frame_half_us[j]);
        }
        OCR1A = (uint16_t)(late_ticks + SERVO_FRAME_HALF_US - used - 1u);
        servo_next_port = (uint8_t)(keep | 0x04u);
        servo_slot = 0u;
    }
}

static void servo_set_urad(const int32_t target_urad[])
{
    uint16_t half_us[CAL_N_JOINTS];
    for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
        half_us[j] = cal_servo_pulse_half_us(j, target_urad[j]);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) /* all at once: no frame mixes two commands */
    {
        for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
            servo_half_us[j] = half_us[j];
        }
    }
}

/* -- pads: ADC0..ADC6 against AVcc, 125 kHz ------------------------------------------------ */
static int pads_read_mn(uint16_t force_mn[])
{
    for (uint8_t i = 0; i < CAL_N_PADS; ++i) {
        ADMUX = (uint8_t)(_BV(REFS0) | i);
        ADCSRA |= _BV(ADSC);
        uint16_t loops = 0u;
        while (ADCSRA & _BV(ADSC)) {
            if (++loops == ADC_TIMEOUT_LOOPS) {
                return -1; /* the ADC never finished: E 5 */
            }
        }
        const uint16_t counts = ADC;
#ifdef RAW_PADS
        force_mn[i] = counts; /* calibration build: the counts themselves */
#else
        force_mn[i] = cal_pad_force_mn(i, counts);
#endif
    }
    return 0;
}

/* -- UART: received bytes through an interrupt into a ring, replies sent by polling ------- */
#define RX_RING 64u
static volatile uint8_t rx_ring[RX_RING];
static volatile uint8_t rx_head, rx_tail;

ISR(USART_RX_vect)
{
    const uint8_t c = UDR0;
    const uint8_t next = (uint8_t)((rx_head + 1u) % RX_RING);
    if (next != rx_tail) { /* full: the byte is lost, and the line fails its CRC */
        rx_ring[rx_head] = c;
        rx_head = next;
    }
}

static void uart_put(uint8_t c)
{
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = c;
}

static void uart_write(const char *data, size_t length)
{
    for (size_t k = 0; k < length; ++k) {
        uart_put((uint8_t)data[k]);
    }
}

/* -- the board ---------------------------------------------------------------------------- */
static void board_init(void)
{
    DDRD |= SERVO_PINS_MASK;
    PORTD &= (uint8_t)~SERVO_PINS_MASK;
    UBRR0 = BAUD_DIVISOR;
    UCSR0A = _BV(U2X0);
    UCSR0B = (uint8_t)(_BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0));
    UCSR0C = (uint8_t)(_BV(UCSZ01) | _BV(UCSZ00));
    ADCSRA = (uint8_t)(_BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0));
    TCCR2A = _BV(WGM21);
    TCCR2B = _BV(CS22); /* 16 MHz / 64 = 250 kHz, 4 us a tick */
    OCR2A = 249u;
    TIMSK2 = _BV(OCIE2A);
    for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
        servo_half_us[j] = cal_servo_pulse_half_us(j, 0);
        frame_half_us[j] = servo_half_us[j];
    }
    servo_slot = CAL_N_JOINTS; /* a rest first, then the first frame */
    servo_next_port = (uint8_t)(PORTD & (uint8_t)~SERVO_PINS_MASK);
    OCR1A = 1999u;
    TCCR1A = 0u;
    TCCR1B = (uint8_t)(_BV(WGM12) | _BV(CS11)); /* CTC, 16 MHz / 8: 0.5 us a tick */
    TIMSK1 = _BV(OCIE1A);
    set_sleep_mode(SLEEP_MODE_IDLE);
}

static void idle(void) /* sleep until the next interrupt (the 1 ms clock at the latest) */
{
    cli();
    if (rx_tail == rx_head) {
        sleep_enable();
        sei();
        sleep_cpu();
        sleep_disable();
    }
    sei();
}

#ifndef PROLEG_STANDALONE
/* -- PL1 mode -------------------------------------------------------------------------------- */
static uint32_t board_time_ms(void *context)
{
    (void)context;
    return now_ms();
}

static int board_read_forces_mn(void *context, uint16_t force_mn[])
{
    (void)context;
    return pads_read_mn(force_mn);
}

static void board_apply_targets_urad(void *context, const int32_t target_urad[])
{
    (void)context;
    servo_set_urad(target_urad);
}

static int uart_get(uint8_t *c)
{
    if (rx_tail == rx_head) {
        return 0;
    }
    *c = rx_ring[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1u) % RX_RING);
    return 1;
}

static char line[PL1_MAX_FRAME_BYTES];
static char reply[PL1_MAX_FRAME_BYTES];

int main(void)
{
    static const pl1_board board = {CAL_N_JOINTS, CAL_N_PADS, board_time_ms,
                                    board_read_forces_mn, board_apply_targets_urad, 0};
    pl1_robot robot;
    board_init();
    sei();
    pl1_init(&robot, &board);
    size_t length = 0u;
    uint8_t discarding = 0u; /* inside a line longer than a frame: until its '\n' */
    for (;;) {
        uint8_t c;
        while (uart_get(&c)) {
            if (discarding) {
                discarding = c != '\n';
                continue;
            }
            if (length == PL1_MAX_FRAME_BYTES) { /* a 257th byte: refuse the line, once */
                uart_write(reply, pl1_refuse_overlong(&robot, reply));
                length = 0u;
                discarding = c != '\n';
                continue;
            }
            line[length++] = (char)c;
            if (c == '\n') {
                uart_write(reply, pl1_answer(&robot, &board, line, length, reply));
                length = 0u;
            }
        }
        pl1_watchdog(&robot, &board);
        idle();
    }
}

#else
/* -- standalone mode ------------------------------------------------------------------------- */
#include "proleg_controller.h"

#define STEP_MS 50u
#if PROLEG_N_PADS != CAL_N_PADS || PROLEG_N_JOINTS != CAL_N_JOINTS
#error "the exported controller's pads and joints differ from calibration.h's"
#endif

static uint32_t now_us(void) /* the 1 ms clock and Timer2's count: 4 us resolution */
{
    uint32_t ms;
    uint8_t ticks, pending;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        ms = clock_ms;
        ticks = TCNT2;
        pending = (uint8_t)(TIFR2 & _BV(OCF2A));
    }
    if (pending && ticks < 125u) {
        ms++; /* the counter wrapped after the atomic block began */
    }
    return ms * 1000ul + 4ul * ticks;
}

/* the log writes each target's float bits: proleg_real must be 32 bits (AVR's double is) */
typedef char proleg_real_is_32_bits[sizeof(proleg_real) == 4u ? 1 : -1];

static char log_line[160];

static size_t put_hex32(char *out, uint32_t v)
{
    static const char hex[] = "0123456789abcdef";
    for (uint8_t k = 0; k < 8u; ++k) {
        out[k] = hex[(v >> (28u - 4u * k)) & 0xFu];
    }
    return 8u;
}

int main(void)
{
    proleg_state state;
    uint16_t force_mn[CAL_N_PADS];
    proleg_real force_n[PROLEG_N_PADS];
    proleg_real target_rad[PROLEG_N_JOINTS];
    int32_t target_urad[CAL_N_JOINTS];
    uint32_t step = 0u, overruns = 0u;
    board_init();
    sei();
    proleg_init(&state);
    static const char banner[] PROGMEM = "# proleg standalone: L,step,time_ms,step_us,overruns,"
                                         "force_mn x I,target x J (float bits, hex)\n";
    for (const char *p = banner; pgm_read_byte(p) != 0u; ++p) {
        uart_put(pgm_read_byte(p));
    }
    uint32_t deadline = now_ms() + STEP_MS;
    for (;;) {
        while ((int32_t)(now_ms() - deadline) < 0) {
            idle();
        }
        const uint32_t started_ms = now_ms();
        const uint32_t started_us = now_us();
        if (pads_read_mn(force_mn) != 0) {
            for (uint8_t i = 0; i < CAL_N_PADS; ++i) {
                force_mn[i] = 0u; /* an ADC that never finishes reads as no touch */
            }
        }
        for (uint8_t i = 0; i < CAL_N_PADS; ++i) {
            force_n[i] = (proleg_real)force_mn[i] / (proleg_real)1000;
        }
        proleg_step(&state, force_n, target_rad);
        for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
            const proleg_real scaled = target_rad[j] * (proleg_real)1000000;
            target_urad[j] = (int32_t)(scaled + (scaled >= 0 ? (proleg_real)0.5 : (proleg_real)-0.5));
        }
        servo_set_urad(target_urad);
        const uint32_t step_us = now_us() - started_us;
        size_t n = 0u;
        log_line[n++] = 'L';
        log_line[n++] = ',';
        n += pl1_format_uint(log_line + n, step);
        log_line[n++] = ',';
        n += pl1_format_uint(log_line + n, started_ms);
        log_line[n++] = ',';
        n += pl1_format_uint(log_line + n, step_us);
        log_line[n++] = ',';
        n += pl1_format_uint(log_line + n, overruns);
        for (uint8_t i = 0; i < CAL_N_PADS; ++i) {
            log_line[n++] = ',';
            n += pl1_format_uint(log_line + n, force_mn[i]);
        }
        for (uint8_t j = 0; j < CAL_N_JOINTS; ++j) {
            union {
                proleg_real real;
                uint32_t bits;
            } value;
            value.real = target_rad[j];
            log_line[n++] = ',';
            n += put_hex32(log_line + n, value.bits);
        }
        log_line[n++] = '\n';
        uart_write(log_line, n);
        ++step;
        /* the overrun policy: a step (with its log line) that ends after the next deadline
         * skips the deadlines missed (no burst of catch-up steps) and counts one overrun */
        deadline += STEP_MS;
        if ((int32_t)(now_ms() - deadline) >= 0) {
            ++overruns;
            while ((int32_t)(now_ms() - deadline) >= 0) {
                deadline += STEP_MS;
            }
        }
    }
}
#endif
