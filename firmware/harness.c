/*
 * The firmware in simavr: loads a .hex into a simulated ATmega8 or ATmega328P at 14.7456 MHz,
 * bridges its UART to a pseudo-terminal (so the Python driver talks to it as to a board on
 * USB), and measures every pulse on OC1A (PB1, channel 0) and OC1B (PB2, channel 1).
 *
 *   harness FIRMWARE.hex MCU [SPEED]
 * prints on stdout, one line each:
 *   UART /dev/pts/N              the port to open, first
 *   PULSE c cycles               a pulse ended on channel c; cycles of the CPU clock it was high
 * The simulation runs at SPEED times the wall clock (1 by default, so that serial timeouts mean
 * what they say; a test takes 10 to be quick). It ends when stdin closes. Lines on stdin set
 * the analog inputs:
 *   ADC c mV                     the voltage on ADCc (0-7), millivolts, from now on
 * AREF is 3000 mV (the pin wired to an ADXL335's 3 V supply), AVCC 5000 mV.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_adc.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_timer.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_hex.h>

#define CPU_HZ 14745600u
#define AREF_MV 3000u
#define VCC_MV 5000u

static int master_fd = -1;
static int uart_ready = 1; /* the UART's input FIFO has room (XON) */
static uint64_t rise_cycle[2];
static int high[2];
static avr_t *avr;
static FILE *out; /* the lines this bench reports; simavr's own chatter goes to stderr */

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    uint8_t byte = (uint8_t)value;
    if (write(master_fd, &byte, 1) < 0) { /* nobody has the port open: the byte is lost */
    }
}

static void uart_xon(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)value, (void)param;
    uart_ready = 1;
}

static void uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)value, (void)param;
    uart_ready = 0;
}

static void pin_change(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    int channel = (int)(intptr_t)param;
    if (value && !high[channel]) {
        rise_cycle[channel] = avr->cycle;
    } else if (!value && high[channel]) {
        fprintf(out, "PULSE %d %llu\n", channel,
                (unsigned long long)(avr->cycle - rise_cycle[channel]));
        fflush(out);
    }
    high[channel] = value != 0;
}

/* simavr 1.6 (Debian 12) maps Timer1's WGM mode 14 to phase-correct PWM; the datasheets of both
 * chips say fast PWM with TOP = ICR1 (simavr bug #579, fixed after 1.6). Put the datasheet's
 * mode back, so the bench simulates the chip, not the bug. */
static void fix_timer1_mode14(avr_t *avr) {
    for (avr_io_t *io = avr->io_port; io; io = io->next) {
        if (strcmp(io->kind, "timer") != 0) continue;
        avr_timer_t *timer = (avr_timer_t *)io;
        if (timer->name != '1' || timer->wgm_op[14].kind == avr_timer_wgm_fast_pwm) continue;
        timer->wgm_op[14] = (avr_timer_wgm_t)AVR_TIMER_WGM_ICFASTPWM();
        fprintf(stderr, "harness: Timer1 mode 14 set to fast PWM (simavr bug #579)\n");
    }
}

/* "ADC c mV" lines from stdin, pieces of a line kept until its line feed */
static void stdin_lines(const char *data, size_t n) {
    static char line[128];
    static size_t length;
    for (size_t i = 0; i < n; ++i) {
        if (data[i] != '\n') {
            if (length < sizeof line - 1) line[length++] = data[i];
            continue;
        }
        line[length] = 0;
        length = 0;
        unsigned channel, mv;
        if (sscanf(line, "ADC %u %u", &channel, &mv) == 2 && channel < 8) {
            avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + channel), mv);
        } else if (line[0]) {
            fprintf(stderr, "harness: not understood on stdin: %s\n", line);
        }
    }
}

static double wall_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

int main(int argc, char **argv) {
    if (argc != 3 && argc != 4) {
        fprintf(stderr, "usage: harness FIRMWARE.hex MCU [SPEED]\n");
        return 2;
    }
    double speed = argc == 4 ? atof(argv[3]) : 1.0;
    if (!(speed > 0)) {
        fprintf(stderr, "harness: SPEED must be a positive number\n");
        return 2;
    }
    out = fdopen(dup(1), "w");
    dup2(2, 1);
    ihex_chunk_p chunks = NULL;
    int n_chunks = read_ihex_chunks(argv[1], &chunks);
    if (n_chunks <= 0) {
        fprintf(stderr, "harness: cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name(argv[2]);
    if (!avr) {
        fprintf(stderr, "harness: simavr knows no %s\n", argv[2]);
        return 2;
    }
    avr_init(avr);
    avr->frequency = CPU_HZ;
    avr->aref = AREF_MV;
    avr->vcc = avr->avcc = VCC_MV;
    avr->log = LOG_ERROR;
    for (int i = 0; i < n_chunks; ++i) {
        if (chunks[i].baseaddr < 0x800000) /* flash; the EEPROM's chunk starts at 0x810000 */
            avr_loadcode(avr, chunks[i].data, chunks[i].size, chunks[i].baseaddr);
    }
    free_ihex_chunks(chunks);
    fix_timer1_mode14(avr);

    int slave_fd;
    char name[256];
    if (openpty(&master_fd, &slave_fd, name, NULL, NULL) < 0) {
        perror("harness: openpty");
        return 2;
    }
    struct termios raw;
    tcgetattr(slave_fd, &raw);
    cfmakeraw(&raw);
    tcsetattr(slave_fd, TCSANOW, &raw);
    tcsetattr(master_fd, TCSANOW, &raw);
    fcntl(master_fd, F_SETFL, fcntl(master_fd, F_GETFL) | O_NONBLOCK);
    fprintf(out, "UART %s\n", name);
    fflush(out);

    uint32_t ioctl_uart = AVR_IOCTL_UART_GETIRQ('0');
    uint32_t uart_flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uart_flags);
    uart_flags &= ~AVR_UART_FLAG_STDIO; /* simavr would echo the firmware's lines on stdout */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uart_flags);
    avr_irq_register_notify(avr_io_getirq(avr, ioctl_uart, UART_IRQ_OUTPUT), uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, ioctl_uart, UART_IRQ_OUT_XON), uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, ioctl_uart, UART_IRQ_OUT_XOFF), uart_xoff, NULL);
    avr_irq_t *uart_in = avr_io_getirq(avr, ioctl_uart, UART_IRQ_INPUT);
    for (int channel = 0; channel < 2; ++channel) {
        avr_irq_t *pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1 + channel);
        avr_irq_register_notify(pin, pin_change, (void *)(intptr_t)channel);
    }

    double start = wall_seconds();
    uint64_t next_poll = 0;
    for (;;) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "harness: the firmware stopped (state %d)\n", state);
            return 1;
        }
        if (avr->cycle < next_poll) continue;
        next_poll = avr->cycle + CPU_HZ / 10000; /* every 0.1 ms of simulated time */
        if (uart_ready) {
            uint8_t byte;
            if (read(master_fd, &byte, 1) == 1) avr_raise_irq(uart_in, byte);
        }
        struct pollfd in = {.fd = 0, .events = POLLIN};
        if (poll(&in, 1, 0) > 0) {
            char buf[256];
            ssize_t got = read(0, buf, sizeof buf - 1);
            if (got <= 0) return 0; /* stdin closed: the test is done */
            buf[got] = 0;
            stdin_lines(buf, (size_t)got);
        }
        double ahead = (double)avr->cycle / CPU_HZ / speed - (wall_seconds() - start);
        if (ahead > 0.001) usleep((useconds_t)(ahead * 1e6));
    }
}
