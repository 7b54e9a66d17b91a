/*
 * Test image for the simavr harness (not product firmware): exercises what the
 * harness must get right, with behaviour simple enough to assert exactly.
 *
 *   UART0 (radio, 57600): every byte is echoed back; some bytes are commands:
 *     'S' use ~2 KB of stack once      (stack high-water mark)
 *     'W' busy-wait 50 ms in the loop  (worst-case loop time)
 *     'X' 20 ms with interrupts off    (XOFF / hardware-overrun accounting)
 *   UART1 (OI, 57600): every byte b is answered with b+1.
 *   Every 200 ms (timer1 tick) the loop sends 0x8E 0x07 on UART1, like an OI poll.
 *
 * RX is interrupt-driven into 64-byte rings, like the Arduino core.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>
#include <util/delay.h>

#define RING 64

typedef struct {
    volatile uint8_t buf[RING];
    volatile uint8_t head, tail;
    volatile uint16_t drops;
} ring_t;

static ring_t rx0, rx1;
static volatile uint32_t ms;
volatile uint8_t sink;

ISR(USART0_RX_vect)
{
    uint8_t c = UDR0;
    uint8_t n = (uint8_t)((rx0.head + 1) % RING);
    if (n != rx0.tail) {
        rx0.buf[rx0.head] = c;
        rx0.head = n;
    } else {
        rx0.drops++;
    }
}

ISR(USART1_RX_vect)
{
    uint8_t c = UDR1;
    uint8_t n = (uint8_t)((rx1.head + 1) % RING);
    if (n != rx1.tail) {
        rx1.buf[rx1.head] = c;
        rx1.head = n;
    } else {
        rx1.drops++;
    }
}

ISR(TIMER1_COMPA_vect) { ms++; }

static int take(ring_t *r)
{
    if (r->head == r->tail)
        return -1;
    uint8_t c = r->buf[r->tail];
    r->tail = (uint8_t)((r->tail + 1) % RING);
    return c;
}

static void put0(uint8_t c)
{
    while (!(UCSR0A & _BV(UDRE0)))
        ;
    UDR0 = c;
}

static void put1(uint8_t c)
{
    while (!(UCSR1A & _BV(UDRE1)))
        ;
    UDR1 = c;
}

static uint32_t now_ms(void)
{
    uint32_t t;
    cli();
    t = ms;
    sei();
    return t;
}

__attribute__((noinline)) static void use_stack(void)
{
    volatile uint8_t big[2048];
    for (uint16_t i = 0; i < sizeof big; i++)
        big[i] = (uint8_t)i;
    sink = big[100];
}

static uint32_t next_poll = 200;

__attribute__((noinline)) void loop(void)
{
    int c;
    while ((c = take(&rx0)) >= 0) {
        put0((uint8_t)c);
        if (c == 'S')
            use_stack();
        else if (c == 'W')
            _delay_ms(50);
        else if (c == 'X') {
            cli();
            _delay_ms(20);
            sei();
        }
    }
    while ((c = take(&rx1)) >= 0)
        put1((uint8_t)(c + 1));
    if ((int32_t)(now_ms() - next_poll) >= 0) {
        next_poll += 200;
        put1(0x8E);
        put1(0x07);
    }
}

int main(void)
{
    /* 57600 baud with U2X, as the Arduino core sets it: UBRR = 34. */
    UCSR0A = _BV(U2X0);
    UBRR0 = 34;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    UCSR1A = _BV(U2X1);
    UBRR1 = 34;
    UCSR1B = _BV(RXEN1) | _BV(TXEN1) | _BV(RXCIE1);
    /* 1 kHz tick: CTC, prescaler 64, 250 counts. */
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
    OCR1A = 249;
    TIMSK1 = _BV(OCIE1A);
    sei();
    for (;;)
        loop();
}
