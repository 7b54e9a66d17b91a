/* Internals of the simavr harness shared by avrsim.c (the ABI) and line.c (UARTs). */
#ifndef PL_AVRSIM_INTERNAL_H
#define PL_AVRSIM_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>

#include "elf_symbols.h"
#include "pipeless_avrsim.h"

/* One serial line between the outside world and one AVR UART. */
typedef struct line {
    struct pl_fw *fw;
    int index;               /* 0 radio, 1 oi */
    avr_uart_t *uart;        /* simavr's UART module */
    avr_irq_t *irq;          /* its IRQ block (UART_IRQ_*) */
    uint32_t line_cycles;    /* one byte (10 bits) at the line's baud rate */
    uint16_t ucsrb;          /* UCSRnB: RXEN bit tells whether the receiver is on */
    /* input: bytes handed in, waiting to be clocked in */
    uint8_t *q;
    size_t qhead, qlen, qcap;
    int xoff;
    int armed;               /* the clock-in timer is pending */
    uint64_t line_free;      /* earliest cycle the next start bit may begin */
    uint64_t bytes_in, bytes_read, xoff_events, hw_overruns;
    uint64_t *done_at;       /* completion cycles of bytes not yet read (small ring) */
    size_t done_head, done_len, done_cap;
    /* Arduino HardwareSerial object (ring-buffer inspection), 0 when absent */
    uint32_t ring_addr;
    uint64_t ring_drops;
    avr_io_read_t udr_read_orig;
    void *udr_read_param;
    /* output: bytes the firmware sent, waiting to be collected */
    uint8_t *out;
    size_t ohead, olen, ocap;
    uint64_t tx_line_free;
    uint64_t bytes_out;
} line;

struct pl_fw {
    avr_t *avr;
    pl_fw_config cfg;
    elfsym_table syms;
    int state;
    line line[2];
    /* stack */
    uint16_t heap_start, ramend, min_sp;
    uint32_t brkval_addr;
    /* main loop */
    avr_flashaddr_t loop_pc;
    int loop_found;
    uint64_t loop_count, loop_last_entry, loop_cycles_max, loop_cycles_last;
    /* pl_fw_avr_time_function: entry pc, the return pc and stack pointer of the call in
     * progress, and the figures */
    avr_flashaddr_t fn_pc, fn_ret;
    int fn_found, fn_active;
    uint16_t fn_sp;
    uint64_t fn_entry, fn_calls, fn_total, fn_min, fn_max;
    /* byte log */
    int logging;
    pl_fw_avr_event *log;
    size_t log_len, log_cap;
};

int line_init(line *l, struct pl_fw *fw, char name, uint32_t baud, const char *serial_symbol);
void line_free(line *l);
void line_fix_timing(line *l);
void line_hand_in(line *l, const uint8_t *data, size_t len);
size_t line_take_out(line *l, uint8_t *buf, size_t cap);

void avrsim_log(struct pl_fw *fw, uint64_t cycle, int uart, int dir, uint8_t byte);

#endif
