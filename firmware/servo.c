/*
 * drivable-servo: the thesis' servo controller (thesis 4.2.1, appendix A.2) for an ATmega8 on a
 * Crumb8-USB board, or an ATmega328P (Arduino Uno / Nano).
 *
 * Timer1 runs at clk/8 from a 14.7456 MHz crystal: one tick is 1 / 1 843 200 s (eq. 4.1,
 * t = p / 1 843 200 s). Fast PWM with TOP = ICR1 gives a 20 ms frame; the pins OC1A (PB1, channel
 * 0, roll) and OC1B (PB2, channel 1, tilt) go high at the frame's start and low at the compare
 * match. The hardware does both, so a pulse is p ticks exactly, whatever the main loop is doing;
 * OCR1x is double-buffered in this mode, so a new command takes effect at the next frame and
 * never cuts a pulse short.
 *
 * Serial protocol (115200 8N1, exact with this crystal), ASCII lines, see firmware/README.md:
 *   request  BODY*HH\n   HH: the sum of BODY's bytes modulo 256, two upper-case hex digits
 *   reply    BODY*HH\n   the same framing
 *   V            -> V 1 drivable-servo <mcu>
 *   S c p        -> S c p         set channel c (0, 1) to p ticks
 *   G c          -> G c p         the pulse channel c sends (0: none yet)
 *   L c          -> L c lo hi     the channel's limits in ticks
 *   L c lo hi    -> L c lo hi     set them (within 1843..4608, 1.0-2.5 ms)
 *   A            -> A x y z       the accelerometer on ADC0-2 (thesis A.1.2, the attitude
 *                                 sensor): each axis the sum of 16 conversions, 0..16368
 *   errors       -> E n           1 checksum, 2 unknown command, 3 bad arguments,
 *                                 4 outside the limits, 5 line too long
 * A channel sends no pulse until its first S: the servo is not pulled anywhere at power-up.
 */
#include <avr/io.h>
#include <stdint.h>

#define F_CPU_HZ 14745600UL
#define BAUD 115200UL
#define UBRR_VALUE ((uint16_t)(F_CPU_HZ / 16 / BAUD - 1)) /* 7: no baud error */
#define FRAME_TICKS 36864u                               /* 20 ms at 1 843 200 ticks/s */
#define HARD_MIN 1843u                                   /* 1.0 ms */
#define HARD_MAX 4608u                                   /* 2.5 ms */
#define LINE_MAX 32
#define VERSION_TEXT "V 2 drivable-servo " MCU_NAME /* 2: the A command */
#define ACCEL_SAMPLES 16u /* conversions summed per axis: 2 more bits, less noise */

#if defined(__AVR_ATmega328P__)
#define MCU_NAME "atmega328p"
#define UART_STATUS UCSR0A
#define UART_DATA UDR0
#define UART_RX_READY (1 << RXC0)
#define UART_TX_READY (1 << UDRE0)
static void uart_init(void) {
    UBRR0H = (uint8_t)(UBRR_VALUE >> 8);
    UBRR0L = (uint8_t)UBRR_VALUE;
    UCSR0B = (1 << RXEN0) | (1 << TXEN0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
}
#elif defined(__AVR_ATmega8__)
#define MCU_NAME "atmega8"
#define UART_STATUS UCSRA
#define UART_DATA UDR
#define UART_RX_READY (1 << RXC)
#define UART_TX_READY (1 << UDRE)
static void uart_init(void) {
    UBRRH = (uint8_t)(UBRR_VALUE >> 8);
    UBRRL = (uint8_t)UBRR_VALUE;
    UCSRB = (1 << RXEN) | (1 << TXEN);
    UCSRC = (1 << URSEL) | (1 << UCSZ1) | (1 << UCSZ0);
}
#else
#error "drivable-servo builds for the ATmega8 and the ATmega328P"
#endif

static uint16_t pulse[2];                     /* ticks, 0: channel off */
static uint16_t limit_lo[2] = {3475u, 3475u}; /* the thesis' usable range (4.2) */
static uint16_t limit_hi[2] = {4375u, 4375u};

static void timer_init(void) {
    /* mode 14: fast PWM, TOP = ICR1; clk/8; outputs connected on each channel's first S */
    ICR1 = FRAME_TICKS - 1;
    TCCR1A = (1 << WGM11);
    TCCR1B = (1 << WGM13) | (1 << WGM12) | (1 << CS11);
}

static void adc_init(void) {
    /* reference: the AREF pin, wired to the accelerometer's supply, so that a reading is a
     * share of that supply as the ADXL335's output is (ratiometric); ADC clock clk/128,
     * 115.2 kHz, inside the 50-200 kHz both datasheets ask for full resolution */
    ADMUX = 0;
    ADCSRA = (1 << ADEN) | (1 << ADPS2) | (1 << ADPS1) | (1 << ADPS0);
}

static uint16_t adc_sum(uint8_t channel) {
    ADMUX = channel; /* AREF, right-adjusted, single-ended ADCn */
    uint16_t sum = 0;
    for (uint8_t i = 0; i < ACCEL_SAMPLES; ++i) {
        ADCSRA |= (1 << ADSC);
        while (ADCSRA & (1 << ADSC)) {
        }
        sum += ADC;
    }
    return sum;
}

#define SAFE_FROM (HARD_MAX + 32u)      /* every pulse has ended by this count */
#define SAFE_UNTIL (FRAME_TICKS - 256u) /* and the next frame is well ahead */

static void set_pulse(uint8_t channel, uint16_t ticks) {
    /* Change the compare register only between the end of the longest pulse and the frame's
     * end. The chip double-buffers OCR1x in this mode anyway; this way a pulse is also whole
     * where a simulator (simavr) applies the write at once. Waits at most 2.6 ms. */
    for (;;) {
        uint16_t now = TCNT1;
        if (now >= SAFE_FROM && now <= SAFE_UNTIL) break;
    }
    /* high from BOTTOM up to and including the match: OCR1x + 1 ticks */
    if (channel == 0) {
        OCR1A = ticks - 1;
        if (!(TCCR1A & (1 << COM1A1))) {
            TCCR1A |= (1 << COM1A1);
            DDRB |= (1 << PB1);
        }
    } else {
        OCR1B = ticks - 1;
        if (!(TCCR1A & (1 << COM1B1))) {
            TCCR1A |= (1 << COM1B1);
            DDRB |= (1 << PB2);
        }
    }
    pulse[channel] = ticks;
}

static void put_byte(uint8_t c) {
    while (!(UART_STATUS & UART_TX_READY)) {
    }
    UART_DATA = c;
}

static const char HEX[] = "0123456789ABCDEF";

static void reply(const char *body) {
    uint8_t sum = 0;
    for (const char *p = body; *p; ++p) {
        sum += (uint8_t)*p;
        put_byte((uint8_t)*p);
    }
    put_byte('*');
    put_byte((uint8_t)HEX[sum >> 4]);
    put_byte((uint8_t)HEX[sum & 0x0F]);
    put_byte('\n');
}

static char *put_uint(char *out, uint16_t v) {
    char digits[6];
    uint8_t n = 0;
    do {
        digits[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (n) {
        *out++ = digits[--n];
    }
    return out;
}

static void reply_numbers(char tag, uint8_t count, const uint16_t *values) {
    char text[LINE_MAX];
    char *p = text;
    *p++ = tag;
    for (uint8_t i = 0; i < count; ++i) {
        *p++ = ' ';
        p = put_uint(p, values[i]);
    }
    *p = 0;
    reply(text);
}

static void reply_error(uint8_t code) {
    char text[4] = {'E', ' ', (char)('0' + code), 0};
    reply(text);
}

static int8_t hex_value(char c) {
    if (c >= '0' && c <= '9') return (int8_t)(c - '0');
    if (c >= 'A' && c <= 'F') return (int8_t)(c - 'A' + 10);
    return -1;
}

/* the numbers after the command letter: at most 3, each 0..65535; -1 on a malformed line */
static int8_t parse_numbers(const char *p, uint16_t *values) {
    int8_t count = 0;
    while (*p) {
        if (*p != ' ') return -1;
        while (*p == ' ') ++p;
        if (!*p) break;
        if (*p < '0' || *p > '9' || count == 3) return -1;
        uint32_t v = 0;
        while (*p >= '0' && *p <= '9') {
            v = v * 10 + (uint32_t)(*p - '0');
            if (v > 65535u) return -1;
            ++p;
        }
        values[count++] = (uint16_t)v;
    }
    return count;
}

static void handle(char *line, uint8_t length) {
    /* BODY*HH */
    if (length < 4 || line[length - 3] != '*') {
        reply_error(1);
        return;
    }
    int8_t hi = hex_value(line[length - 2]), lo = hex_value(line[length - 1]);
    uint8_t sum = 0;
    for (uint8_t i = 0; i < length - 3; ++i) sum += (uint8_t)line[i];
    if (hi < 0 || lo < 0 || (uint8_t)((hi << 4) | lo) != sum) {
        reply_error(1);
        return;
    }
    line[length - 3] = 0;
    uint16_t v[3];
    int8_t n = parse_numbers(line + 1, v);
    if (n < 0) {
        reply_error(3);
        return;
    }
    switch (line[0]) {
    case 'V':
        if (n != 0) break;
        reply(VERSION_TEXT);
        return;
    case 'S':
        if (n != 2 || v[0] > 1) break;
        if (v[1] < limit_lo[v[0]] || v[1] > limit_hi[v[0]]) {
            reply_error(4);
            return;
        }
        set_pulse((uint8_t)v[0], v[1]);
        reply_numbers('S', 2, v);
        return;
    case 'G':
        if (n != 1 || v[0] > 1) break;
        v[1] = pulse[v[0]];
        reply_numbers('G', 2, v);
        return;
    case 'A':
        if (n != 0) break;
        for (uint8_t c = 0; c < 3; ++c) v[c] = adc_sum(c);
        reply_numbers('A', 3, v);
        return;
    case 'L':
        if ((n != 1 && n != 3) || v[0] > 1) break;
        if (n == 3) {
            uint16_t now = pulse[v[0]];
            if (v[1] < HARD_MIN || v[2] > HARD_MAX || v[1] > v[2] ||
                (now && (now < v[1] || now > v[2]))) {
                reply_error(4);
                return;
            }
            limit_lo[v[0]] = v[1];
            limit_hi[v[0]] = v[2];
        }
        v[1] = limit_lo[v[0]];
        v[2] = limit_hi[v[0]];
        reply_numbers('L', 3, v);
        return;
    default:
        reply_error(2);
        return;
    }
    reply_error(3);
}

int main(void) {
    char line[LINE_MAX];
    uint8_t length = 0, overflow = 0;
    timer_init();
    uart_init();
    adc_init();
    for (;;) {
        if (!(UART_STATUS & UART_RX_READY)) continue;
        char c = (char)UART_DATA;
        if (c == '\r') continue;
        if (c != '\n') {
            if (length < LINE_MAX - 1) {
                line[length++] = c;
            } else {
                overflow = 1;
            }
            continue;
        }
        if (overflow) {
            reply_error(5);
        } else if (length) {
            line[length] = 0;
            handle(line, length);
        }
        length = 0;
        overflow = 0;
    }
}
