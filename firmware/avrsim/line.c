/*
 * One serial line into and out of an AVR UART under simavr.
 *
 * In: bytes handed in queue here and are clocked into simavr's receiver by a cycle
 * timer, one byte per 10 bit times of the line's baud rate (or of the UART's own
 * setting if that is slower, so simavr's receive pump never falls behind), and only
 * while RXEN is set and simavr has not raised XOFF (its 64-byte FIFO is full).
 * Nothing is lost in emulation; what the real ATmega would have lost is counted:
 *   hw_overruns  a byte completed while the 2-byte hardware buffer held 2 unread bytes;
 *   ring_drops   the Arduino core's RX ISR found its 64-byte ring full (read from RAM
 *                at the moment the ISR reads UDR, exactly when the core decides).
 * Out: every UDR write is collected, timestamped at the cycle its start bit goes on
 * the wire (the transmitter shifts one byte per 10 bit times).
 */
#include "avrsim_internal.h"

#include <stdlib.h>
#include <string.h>

/* Arduino AVR core 1.8.x HardwareSerial layout (SERIAL_RX_BUFFER_SIZE 64). */
#define HWSERIAL_SIZE 157
#define HWSERIAL_UDR_PTR 22
#define HWSERIAL_RX_HEAD 25
#define HWSERIAL_RX_TAIL 26
#define HWSERIAL_RX_SIZE 64

/* simavr counts a parity bit in every frame (11 bits for 8N1); put the real frame
 * length back so its receive pump, UDRE timing and our timestamps match the ATmega. */
void line_fix_timing(line *l)
{
    avr_t *avr = l->fw->avr;
    avr_uart_t *u = l->uart;
    uint32_t ubrr = avr_regbit_get(avr, u->ubrrl) | (avr_regbit_get(avr, u->ubrrh) << 8);
    uint32_t bit = (ubrr + 1) * (avr_regbit_get(avr, u->u2x) ? 8u : 16u);
    static const int databits[] = {5, 6, 7, 8, 8, 8, 8, 9};
    int db = databits[avr_regbit_get(avr, u->ucsz) | (avr_regbit_get(avr, u->ucsz2) << 2)];
    int parity = ((avr->data[u->r_ucsrc] >> 4) & 3) ? 1 : 0;
    int stop = 1 + avr_regbit_get(avr, u->usbs);
    u->cycles_per_byte = (avr_cycle_count_t)bit * (uint32_t)(1 + db + parity + stop);
}

static uint64_t byte_cycles(line *l)
{
    line_fix_timing(l);
    uint64_t c = l->line_cycles;
    if (l->uart->cycles_per_byte > c)
        c = l->uart->cycles_per_byte;
    return c;
}

static int grow(void **buf, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return 0;
    size_t n = *cap ? *cap : 256;
    while (n < need)
        n *= 2;
    void *p = realloc(*buf, n * elem);
    if (!p)
        return -1;
    *buf = p;
    *cap = n;
    return 0;
}

/* Ring queues: (head, len) over a buffer of cap; growing keeps order by unwrapping. */
static int ring_push_u8(uint8_t **buf, size_t *head, size_t *len, size_t *cap, uint8_t v)
{
    if (*len == *cap) {
        size_t old = *cap;
        uint8_t *tmp = malloc(old ? old : 1);
        if (!tmp)
            return -1;
        for (size_t i = 0; i < *len; i++)
            tmp[i] = (*buf)[(*head + i) % old];
        if (grow((void **)buf, cap, *len + 1, 1) != 0) {
            free(tmp);
            return -1;
        }
        memcpy(*buf, tmp, *len);
        free(tmp);
        *head = 0;
    }
    (*buf)[(*head + *len) % *cap] = v;
    (*len)++;
    return 0;
}

static int ring_push_u64(uint64_t **buf, size_t *head, size_t *len, size_t *cap, uint64_t v)
{
    if (*len == *cap) {
        size_t old = *cap;
        uint64_t *tmp = malloc((old ? old : 1) * sizeof *tmp);
        if (!tmp)
            return -1;
        for (size_t i = 0; i < *len; i++)
            tmp[i] = (*buf)[(*head + i) % old];
        if (grow((void **)buf, cap, *len + 1, sizeof **buf) != 0) {
            free(tmp);
            return -1;
        }
        memcpy(*buf, tmp, *len * sizeof *tmp);
        free(tmp);
        *head = 0;
    }
    (*buf)[(*head + *len) % *cap] = v;
    (*len)++;
    return 0;
}

static avr_cycle_count_t clock_in(avr_t *avr, avr_cycle_count_t when, void *param);

static void arm(line *l)
{
    avr_t *avr = l->fw->avr;
    if (l->armed || l->qlen == 0 || l->xoff)
        return;
    uint64_t at = l->line_free > avr->cycle ? l->line_free : avr->cycle + 1;
    l->armed = 1;
    avr_cycle_timer_register(avr, at - avr->cycle, clock_in, l);
}

static avr_cycle_count_t clock_in(avr_t *avr, avr_cycle_count_t when, void *param)
{
    line *l = param;
    if (l->qlen == 0 || l->xoff) {
        l->armed = 0;
        return 0;
    }
    uint64_t bc = byte_cycles(l);
    if (!avr_regbit_get(avr, l->uart->rxen))
        return when + bc; /* receiver off (before Serial.begin): hold the bytes */

    /* Would real hardware have overrun? Count bytes complete but still unread. */
    size_t unread = 0;
    for (size_t i = 0; i < l->done_len; i++)
        if (l->done_at[(l->done_head + i) % l->done_cap] <= when)
            unread++;
    if (unread >= 3)
        l->hw_overruns++;

    uint8_t b = l->q[l->qhead];
    l->qhead = (l->qhead + 1) % l->qcap;
    l->qlen--;
    uint64_t done = when + bc;
    ring_push_u64(&l->done_at, &l->done_head, &l->done_len, &l->done_cap, done);
    l->bytes_in++;
    l->line_free = done;
    avrsim_log(l->fw, done, l->index, PL_AVR_DIR_IN, b);
    avr_raise_irq(l->irq + UART_IRQ_INPUT, b); /* may raise XOFF synchronously */
    if (l->qlen && !l->xoff)
        return done;
    l->armed = 0;
    return 0;
}

static void on_xon(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    line *l = param;
    if (value) {
        l->xoff = 0;
        arm(l);
    }
}

static void on_xoff(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    line *l = param;
    if (value && !l->xoff) {
        l->xoff = 1;
        l->xoff_events++;
    }
}

static void on_output(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    line *l = param;
    avr_t *avr = l->fw->avr;
    line_fix_timing(l);
    uint64_t start = l->tx_line_free > avr->cycle ? l->tx_line_free : avr->cycle;
    l->tx_line_free = start + l->uart->cycles_per_byte;
    ring_push_u8(&l->out, &l->ohead, &l->olen, &l->ocap, (uint8_t)value);
    l->bytes_out++;
    avrsim_log(l->fw, start, l->index, PL_AVR_DIR_OUT, (uint8_t)value);
}

/* Wraps simavr's UDR read: the moment the firmware (its RX ISR) takes a byte. */
static uint8_t on_udr_read(avr_t *avr, avr_io_addr_t addr, void *param)
{
    line *l = param;
    int had = avr_regbit_get(avr, l->uart->rxc.raised) && l->uart->input.read != l->uart->input.write;
    if (had && l->ring_addr) {
        uint8_t *obj = avr->data + l->ring_addr;
        uint16_t udr_ptr = (uint16_t)(obj[HWSERIAL_UDR_PTR] | (obj[HWSERIAL_UDR_PTR + 1] << 8));
        if (udr_ptr != l->uart->r_udr) {
            l->ring_addr = 0; /* not the layout we know: say "unknown" rather than guess */
        } else {
            uint8_t head = obj[HWSERIAL_RX_HEAD], tail = obj[HWSERIAL_RX_TAIL];
            if ((uint8_t)((head + 1) % HWSERIAL_RX_SIZE) == tail)
                l->ring_drops++;
        }
    }
    uint8_t v = l->udr_read_orig(avr, addr, l->udr_read_param);
    if (had) {
        l->bytes_read++;
        if (l->done_len) {
            l->done_head = (l->done_head + 1) % l->done_cap;
            l->done_len--;
        }
    }
    return v;
}

int line_init(line *l, struct pl_fw *fw, char name, uint32_t baud, const char *serial_symbol)
{
    memset(l, 0, sizeof *l);
    l->fw = fw;
    l->index = name - '0';
    avr_t *avr = fw->avr;
    for (avr_io_t *io = avr->io_port; io; io = io->next) {
        if (io->kind && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == name) {
            l->uart = (avr_uart_t *)io;
            break;
        }
    }
    if (!l->uart)
        return -1;
    uint32_t flags = 0; /* no stdio echo, no usleep when the firmware polls UCSRA */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(name), &flags);
    l->irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(name), 0);
    if (!l->irq)
        return -1;
    avr_irq_register_notify(l->irq + UART_IRQ_OUTPUT, on_output, l);
    avr_irq_register_notify(l->irq + UART_IRQ_OUT_XON, on_xon, l);
    avr_irq_register_notify(l->irq + UART_IRQ_OUT_XOFF, on_xoff, l);
    l->line_cycles = (uint32_t)(((uint64_t)fw->avr->frequency * 10u + baud / 2u) / baud);

    int io = AVR_DATA_TO_IO(l->uart->r_udr);
    l->udr_read_orig = avr->io[io].r.c;
    l->udr_read_param = avr->io[io].r.param;
    if (!l->udr_read_orig)
        return -1;
    avr->io[io].r.c = on_udr_read;
    avr->io[io].r.param = l;

    const elfsym *s = elfsym_find(&fw->syms, serial_symbol);
    if (s && s->value >= ELFSYM_DATA_BASE && s->size == HWSERIAL_SIZE)
        l->ring_addr = s->value - ELFSYM_DATA_BASE;
    return 0;
}

void line_free(line *l)
{
    free(l->q);
    free(l->out);
    free(l->done_at);
    memset(l, 0, sizeof *l);
}

void line_hand_in(line *l, const uint8_t *data, size_t len)
{
    if (!l->uart)
        return;
    for (size_t i = 0; i < len; i++)
        if (ring_push_u8(&l->q, &l->qhead, &l->qlen, &l->qcap, data[i]) != 0)
            break;
    arm(l);
}

size_t line_take_out(line *l, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && l->olen) {
        buf[n++] = l->out[l->ohead];
        l->ohead = (l->ohead + 1) % l->ocap;
        l->olen--;
    }
    return n;
}
