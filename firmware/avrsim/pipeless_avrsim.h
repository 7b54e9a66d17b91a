/*
 * Measurement entry points of build/libpipeless_avrsim.so, beyond the shared
 * firmware-in-the-loop ABI (firmware/sil/pipeless_fw_abi.h, implemented exactly).
 *
 * Time base: the ATmega2560 runs at 16 MHz; simulated time in microseconds is
 * cycles / 16. Every UART byte is timestamped in cycles:
 *   - host/Create -> firmware (dir PL_AVR_DIR_IN): the cycle its stop bit ends, i.e. the
 *     moment the byte is complete in the AVR's receiver (start bit + 10 bit times);
 *   - firmware -> host/Create (dir PL_AVR_DIR_OUT): the cycle its start bit goes on the
 *     line (the UDR write, or later if the transmitter was still shifting a byte).
 */
#ifndef PIPELESS_AVRSIM_H
#define PIPELESS_AVRSIM_H

#include "pipeless_fw_abi.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PL_AVR_UART_RADIO 0 /* UART0 */
#define PL_AVR_UART_OI 1    /* UART1 */
#define PL_AVR_DIR_IN 0
#define PL_AVR_DIR_OUT 1

/* State of the emulated core (simavr's cpu_* states, plus our own verdicts). */
#define PL_AVR_STATE_RUNNING 0
#define PL_AVR_STATE_DONE 1    /* firmware returned from main / slept with interrupts off */
#define PL_AVR_STATE_CRASHED 2 /* simavr reported a crash (bad opcode, watchdog, ...) */

typedef struct pl_fw_avr_stats {
    uint64_t cycle;           /* current simulated cycle */
    uint32_t frequency;       /* 16000000 */
    int32_t state;            /* PL_AVR_STATE_* */
    /* Stack: RAM from the heap start to RAMEND is painted with 0xA5 before the first
     * instruction; stack_free_bytes counts the contiguous painted bytes left above the
     * heap (never touched). stack_free_sp is the same figure from the lowest SP seen. */
    int32_t stack_free_bytes;
    int32_t stack_free_sp;
    uint16_t heap_start;      /* first RAM byte not used by .data/.bss */
    uint16_t ramend;
    /* Main loop: cycles between consecutive entries of the loop marker function
     * (_Z4loopv / loop / the Arduino core's serialEventRun, called after every loop(),
     * or a name given with pl_fw_avr_set_loop_symbol). */
    uint64_t loop_count;
    uint64_t loop_cycles_max;
    uint64_t loop_cycles_last;
    int32_t loop_symbol_found; /* 0 when the image has no such symbol */
    /* Per UART [0]=radio, [1]=oi. */
    uint64_t bytes_in[2];      /* bytes clocked into the UART */
    uint64_t bytes_out[2];     /* bytes the firmware sent */
    uint64_t bytes_held[2];    /* handed in but not yet clocked in (line busy, XOFF, RX off) */
    uint64_t xoff_events[2];   /* times simavr's receiver said XOFF (its FIFO is full) */
    /* Bytes that real hardware would have lost: a byte completed while the ATmega's
     * two-byte receive buffer still held two unread bytes (data overrun). */
    uint64_t hw_overruns[2];
    /* Bytes the Arduino core's software ring buffer had no room for (the RX ISR drops
     * them); -1 when the image has no Serial/Serial1 objects to inspect. */
    int64_t ring_drops[2];
} pl_fw_avr_stats;

typedef struct pl_fw_avr_event {
    uint64_t cycle;
    uint8_t uart; /* PL_AVR_UART_* */
    uint8_t dir;  /* PL_AVR_DIR_* */
    uint8_t byte;
    uint8_t pad;
} pl_fw_avr_event;

/* Fill *out; returns 0, or -1 on a NULL argument. */
int pl_fw_avr_stats_get(pl_fw *fw, pl_fw_avr_stats *out);

/* Start a new window for the worst-case loop time (e.g. after boot). */
void pl_fw_avr_reset_loop_max(pl_fw *fw);

/* Byte log with cycle timestamps (off by default). Drained oldest first. */
void pl_fw_avr_set_logging(pl_fw *fw, int on);
size_t pl_fw_avr_log_read(pl_fw *fw, pl_fw_avr_event *buf, size_t cap);

/* Use another function as the main-loop marker; returns 0 if found in the ELF. */
int pl_fw_avr_set_loop_symbol(pl_fw *fw, const char *name);

/* Address (data space) of a RAM symbol of the image, or -1; and read RAM. */
long pl_fw_avr_symbol(pl_fw *fw, const char *name, uint32_t *size);
int pl_fw_avr_read_ram(pl_fw *fw, uint32_t addr, uint8_t *buf, size_t len);

/* Live instances of this library, oldest first (at most cap written); returns the
 * total count. For attaching measurements to instances another loader created. */
size_t pl_fw_avr_instances(pl_fw **out, size_t cap);

/* Cycles spent inside one function (entry to its return, interrupts included), e.g. the
 * frame signature pl_sign_mac: calls, total, min and max. The function must not be inlined
 * (its symbol is its one copy). */
typedef struct pl_fw_avr_fn_stats {
    uint64_t calls, cycles_total, cycles_min, cycles_max;
} pl_fw_avr_fn_stats;
/* Time this function from now on (0; -1 when the image has no such symbol; a copy LTO
 * specialised, "name.constprop.N", counts as the function). */
int pl_fw_avr_time_function(pl_fw *fw, const char *name);
int pl_fw_avr_function_stats(pl_fw *fw, pl_fw_avr_fn_stats *out);

#ifdef __cplusplus
}
#endif
#endif
