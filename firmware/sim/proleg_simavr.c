/* proleg_simavr.c: the ATmega328P firmware in simavr, with its UART on a pseudo-terminal,
 * its pads' ADC pins fed from the command line or a schedule, and its servo pulses logged.
 * tests/test_firmware.py drives it; a person can too (docs/hardware.md, "Firmware"):
 *
 *   build/proleg-simavr FIRMWARE.elf [--link PATH] [--uart-log FILE] [--pulses FILE]
 *                       [--adc MV,MV,...] [--adc-schedule FILE] [--run-ms MS] [--fast]
 *
 * --link PATH       also make PATH a symbolic link to the pseudo-terminal (its name is the
 *                   first line on standard output)
 * --uart-log FILE   every byte the firmware sends, also to FILE
 * --pulses FILE     one line per servo pulse: "pin rise_cycle width_cycles" (PD pin 2..7;
 *                   16 cycles a microsecond)
 * --adc MV,...      the pads' pins ADC0.. in millivolts (default 0: no touch)
 * --adc-schedule F  lines "ms mv0 mv1 ...": from simulated ms on, the pins read these
 * --run-ms MS       stop after MS simulated milliseconds (default: at SIGTERM or SIGINT)
 * --fast            do not wait for real time while the firmware sleeps (the clock of the
 *                   simulated board then runs as fast as the simulation)
 */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#define N_ADC 8
#define MAX_SCHEDULE 4096

static volatile sig_atomic_t stopping;
static int master = -1;
static FILE *uart_log;
static FILE *pulses;
static int xoff;
static avr_cycle_count_t rise[8];

static void on_signal(int signal_number)
{
    (void)signal_number;
    stopping = 1;
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    const unsigned char byte = (unsigned char)value;
    if (master >= 0) {
        ssize_t done = write(master, &byte, 1u);
        (void)done;
    }
    if (uart_log) {
        fputc(byte, uart_log);
        if (byte == '\n') {
            fflush(uart_log);
        }
    }
}

static void uart_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xoff = 0;
}

static void uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xoff = 1;
}

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
    avr_t *avr = (avr_t *)param;
    const unsigned pin = irq->irq - IOPORT_IRQ_PIN0;
    if (value) {
        rise[pin] = avr->cycle;
    } else if (rise[pin] && pulses) {
        fprintf(pulses, "%u %llu %llu\n", pin, (unsigned long long)rise[pin],
                (unsigned long long)(avr->cycle - rise[pin]));
    }
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr, (void)how_long;
}

typedef struct {
    double ms;
    unsigned mv[N_ADC];
} adc_row;

static adc_row schedule[MAX_SCHEDULE];

static void set_adc(avr_t *avr, const unsigned mv[N_ADC])
{
    for (int i = 0; i < N_ADC; ++i) {
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i), mv[i]);
    }
}

static int parse_mv(const char *text, unsigned mv[N_ADC])
{
    char *end;
    for (int i = 0; i < N_ADC; ++i) {
        mv[i] = 0u;
    }
    for (int i = 0; i < N_ADC && *text; ++i) {
        mv[i] = (unsigned)strtoul(text, &end, 10);
        if (end == text) {
            return -1;
        }
        text = *end == ',' ? end + 1 : end;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *firmware = NULL, *link_path = NULL, *schedule_path = NULL;
    unsigned mv[N_ADC] = {0};
    double run_ms = -1.0;
    int fast = 0;
    for (int k = 1; k < argc; ++k) {
        const char *arg = argv[k];
        const char *value = k + 1 < argc ? argv[k + 1] : NULL;
        if (!strcmp(arg, "--fast")) {
            fast = 1;
        } else if (value && !strcmp(arg, "--link")) {
            link_path = argv[++k];
        } else if (value && !strcmp(arg, "--uart-log")) {
            uart_log = fopen(argv[++k], "w");
        } else if (value && !strcmp(arg, "--pulses")) {
            pulses = fopen(argv[++k], "w");
        } else if (value && !strcmp(arg, "--adc")) {
            if (parse_mv(argv[++k], mv)) {
                fprintf(stderr, "proleg-simavr: --adc wants millivolts MV,MV,...\n");
                return 2;
            }
        } else if (value && !strcmp(arg, "--adc-schedule")) {
            schedule_path = argv[++k];
        } else if (value && !strcmp(arg, "--run-ms")) {
            run_ms = atof(argv[++k]);
        } else if (!firmware && arg[0] != '-') {
            firmware = arg;
        } else {
            fprintf(stderr, "proleg-simavr: unknown argument %s (see the source's header)\n", arg);
            return 2;
        }
    }
    if (!firmware) {
        fprintf(stderr, "usage: proleg-simavr FIRMWARE.elf [options] (see the source's header)\n");
        return 2;
    }
    int n_schedule = 0, next_row = 0;
    if (schedule_path) {
        FILE *file = fopen(schedule_path, "r");
        char text[512];
        while (file && n_schedule < MAX_SCHEDULE && fgets(text, sizeof text, file)) {
            adc_row *row = &schedule[n_schedule];
            int used = 0;
            if (sscanf(text, "%lf %n", &row->ms, &used) != 1) {
                continue;
            }
            char *p = text + used;
            for (int i = 0; i < N_ADC; ++i) {
                row->mv[i] = (unsigned)strtoul(p, &p, 10);
            }
            ++n_schedule;
        }
        if (!file) {
            fprintf(stderr, "proleg-simavr: cannot read %s\n", schedule_path);
            return 2;
        }
        fclose(file);
    }
    elf_firmware_t image;
    memset(&image, 0, sizeof image);
    if (elf_read_firmware(firmware, &image) != 0) {
        fprintf(stderr, "proleg-simavr: cannot read the firmware %s\n", firmware);
        return 2;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "proleg-simavr: simavr has no atmega328p\n");
        return 2;
    }
    avr_init(avr);
    image.frequency = 16000000u;
    avr_load_firmware(avr, &image);
    avr->frequency = 16000000u;
    avr->vcc = avr->avcc = avr->aref = 5000u;
    if (fast) {
        avr->sleep = no_sleep;
    }
    /* the UART: no console echo, no sleeping on polls; bytes to the pty and the log */
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff, NULL);
    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    for (int pin = 2; pin < 8; ++pin) {
        avr_irq_register_notify(
            avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_PIN0 + pin), pin_changed,
            avr);
    }
    set_adc(avr, mv);
    int slave = -1;
    char name[256];
    if (openpty(&master, &slave, name, NULL, NULL) != 0) {
        fprintf(stderr, "proleg-simavr: no pseudo-terminal: %s\n", strerror(errno));
        return 2;
    }
    struct termios raw;
    tcgetattr(slave, &raw);
    cfmakeraw(&raw);
    tcsetattr(slave, TCSANOW, &raw);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    if (link_path) {
        unlink(link_path);
        if (symlink(name, link_path) != 0) {
            fprintf(stderr, "proleg-simavr: cannot link %s: %s\n", link_path, strerror(errno));
            return 2;
        }
    }
    printf("%s\n", name);
    fflush(stdout);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    const avr_cycle_count_t poll_cycles = 800u; /* 50 us */
    const avr_cycle_count_t end_cycle =
        run_ms >= 0 ? (avr_cycle_count_t)(run_ms * 16000.0) : (avr_cycle_count_t)-1;
    avr_cycle_count_t next_poll = 0;
    int status = 0;
    while (!stopping && avr->cycle < end_cycle) {
        const int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "proleg-simavr: the firmware %s at cycle %llu\n",
                    state == cpu_Done ? "stopped" : "crashed", (unsigned long long)avr->cycle);
            status = 1;
            break;
        }
        if (avr->cycle < next_poll) {
            continue;
        }
        next_poll = avr->cycle + poll_cycles;
        while (next_row < n_schedule && avr->cycle >= schedule[next_row].ms * 16000.0) {
            set_adc(avr, schedule[next_row++].mv);
        }
        for (int k = 0; k < 4 && !xoff && avr->cycle > 16000u; ++k) { /* booted: 1 ms */
            unsigned char byte;
            if (read(master, &byte, 1u) != 1) {
                break;
            }
            avr_raise_irq(uart_in, byte);
        }
    }
    if (pulses) {
        fclose(pulses);
    }
    if (uart_log) {
        fclose(uart_log);
    }
    if (link_path) {
        unlink(link_path);
    }
    close(slave);
    close(master);
    return status;
}
