/*
 * build/libpipeless_avrsim.so: the real ATmega2560 image under libsimavr, behind the
 * firmware-in-the-loop ABI of firmware/sil/pipeless_fw_abi.h (implemented exactly),
 * plus the measurement entry points of pipeless_avrsim.h.
 *
 * Time: simulated microseconds = cycles / 16 (avr->frequency = 16 MHz). The Arduino
 * core's millis() runs off timer0 inside simavr, so firmware time follows cycles.
 *
 * UART bridging (line.c has the per-UART model): bytes handed in are clocked into the
 * UART at the line's baud rate, one start bit after the previous byte's stop bit, and
 * only while the receiver is enabled and simavr's receiver has not said XOFF, so no
 * byte is lost in emulation; whether real hardware would have lost one is counted
 * separately (hw_overruns, ring_drops).
 */
#include "avrsim_internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <simavr/avr_eeprom.h>
#include <simavr/sim_elf.h>

#define AVR_FREQUENCY 16000000u
#define STACK_PAINT 0xA5
#define R_SPL_ADDR 0x5D
#define R_SPH_ADDR 0x5E

static char g_error[512];

/* Every live instance, oldest first: lets a measurement tool find the instances that
 * another loader (the simulator's firmware target) created from this same library. */
#define MAX_INSTANCES 64
static pl_fw *g_instances[MAX_INSTANCES];

static void register_instance(pl_fw *fw)
{
    for (int i = 0; i < MAX_INSTANCES; i++)
        if (!g_instances[i]) {
            g_instances[i] = fw;
            return;
        }
}

static void unregister_instance(pl_fw *fw)
{
    for (int i = 0; i < MAX_INSTANCES; i++)
        if (g_instances[i] == fw) {
            memmove(&g_instances[i], &g_instances[i + 1],
                    (size_t)(MAX_INSTANCES - 1 - i) * sizeof g_instances[0]);
            g_instances[MAX_INSTANCES - 1] = NULL;
            return;
        }
}

size_t pl_fw_avr_instances(pl_fw **out, size_t cap)
{
    size_t n = 0;
    for (int i = 0; i < MAX_INSTANCES && g_instances[i]; i++) {
        if (out && n < cap)
            out[n] = g_instances[i];
        n++;
    }
    return n;
}

static void set_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(g_error, sizeof g_error, fmt, ap);
    va_end(ap);
}

/* simavr logs through one global logger; keep its errors as our last error instead
 * of letting it print into the host's stdout (which may be carrying --json). */
static void quiet_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    (void)avr;
    if (level <= LOG_ERROR) {
        char msg[256];
        vsnprintf(msg, sizeof msg, fmt, ap);
        size_t n = strlen(msg);
        while (n && (msg[n - 1] == '\n' || msg[n - 1] == '\r'))
            msg[--n] = 0;
        snprintf(g_error, sizeof g_error, "simavr: %s", msg);
    }
}

/* The raw run loop usleep()s while the core sleeps; we want no wall-clock waits. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

/* A timer at the advance target bounds a sleeping core's jump forward. */
static avr_cycle_count_t stop_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0;
}

int pl_fw_abi_version(void) { return PL_FW_ABI_VERSION; }

const char *pl_fw_last_error(void) { return g_error; }

static uint32_t data_symbol(const elfsym_table *t, const char *name, uint32_t fallback)
{
    const elfsym *s = elfsym_find(t, name);
    if (!s || s->value < ELFSYM_DATA_BASE)
        return fallback;
    return s->value - ELFSYM_DATA_BASE;
}

static void find_loop_marker(pl_fw *fw, const char *name)
{
    /* loop() itself, else the Arduino core's serialEventRun(), which main() calls once
     * after every loop() and which survives LTO inlining loop() into main(). */
    static const char *defaults[] = {"_Z4loopv", "loop", "_Z14serialEventRunv", NULL};
    fw->loop_pc = 0;
    fw->loop_found = 0;
    for (int i = 0; name ? i == 0 : defaults[i] != NULL; i++) {
        const elfsym *s = elfsym_find(&fw->syms, name ? name : defaults[i]);
        if (s && s->value < ELFSYM_DATA_BASE) {
            fw->loop_pc = s->value; /* byte address in flash, as simavr's pc */
            fw->loop_found = 1;
            return;
        }
    }
}

pl_fw *pl_fw_create(const pl_fw_config *cfg)
{
    g_error[0] = 0;
    if (!cfg) {
        set_error("pl_fw_create: config is NULL");
        return NULL;
    }
    if (!cfg->elf_path || !*cfg->elf_path) {
        set_error("pl_fw_create: no firmware image given (elf_path); build the Mega image "
                  "with `make firmware` (build/firmware/pipeless.elf)");
        return NULL;
    }
    FILE *probe = fopen(cfg->elf_path, "rb");
    if (!probe) {
        set_error("pl_fw_create: cannot open firmware image '%s' (build it with `make firmware`)",
                  cfg->elf_path);
        return NULL;
    }
    fclose(probe);
    if (cfg->radio_baud < 300 || cfg->oi_baud < 300) {
        set_error("pl_fw_create: baud rates must be >= 300 (radio %u, oi %u)",
                  (unsigned)cfg->radio_baud, (unsigned)cfg->oi_baud);
        return NULL;
    }

    avr_global_logger_set(quiet_logger);
    pl_fw *fw = calloc(1, sizeof *fw);
    if (!fw) {
        set_error("pl_fw_create: out of memory");
        return NULL;
    }
    elf_firmware_t *f = calloc(1, sizeof *f);
    if (!f || elf_read_firmware(cfg->elf_path, f) != 0 || f->flashsize == 0) {
        set_error("pl_fw_create: '%s' is not a loadable AVR ELF image", cfg->elf_path);
        free(f);
        free(fw);
        return NULL;
    }
    /* Arduino images carry no .mmcu section: the Mega is an ATmega2560 at 16 MHz. */
    if (f->mmcu[0] == 0)
        snprintf(f->mmcu, sizeof f->mmcu, "atmega2560");
    if (strcmp(f->mmcu, "atmega2560") != 0) {
        set_error("pl_fw_create: '%s' is built for %s, not atmega2560", cfg->elf_path, f->mmcu);
        free(f->flash);
        free(f->eeprom);
        free(f);
        free(fw);
        return NULL;
    }
    f->frequency = AVR_FREQUENCY;
    avr_t *avr = avr_make_mcu_by_name(f->mmcu);
    if (!avr) {
        set_error("pl_fw_create: simavr has no atmega2560 core");
        free(f->flash);
        free(f->eeprom);
        free(f);
        free(fw);
        return NULL;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, f);
    avr->frequency = AVR_FREQUENCY;
    avr->sleep = no_sleep;
    free(f->flash);
    free(f->eeprom);
    free(f);

    /* The sketch reads its robot id and OI model from EEPROM bytes 0..2 when byte 0 is
     * 0xA5 (firmware/arduino/pipeless/pipeless.ino): one image serves every robot. */
    /* The key and timestamp mark follow (firmware/src/pl_eeprom.h) when an image is given. */
    if (cfg->eeprom != NULL && cfg->eeprom_len > 0) {
        uint32_t n = cfg->eeprom_len <= avr->e2end + 1u ? cfg->eeprom_len : avr->e2end + 1u;
        avr_eeprom_desc_t d = {.ee = (uint8_t *)cfg->eeprom, .offset = 0, .size = n};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
    }
    if (cfg->robot_id != 0 || cfg->oi_model != 0) {
        uint8_t ee[3] = {0xA5, cfg->robot_id, cfg->oi_model};
        avr_eeprom_desc_t d = {.ee = ee, .offset = 0, .size = sizeof ee};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
    }

    fw->avr = avr;
    fw->cfg = *cfg;
    fw->cfg.elf_path = NULL;
    elfsym_load(&fw->syms, cfg->elf_path);
    find_loop_marker(fw, NULL);

    /* Paint RAM above .data/.bss up to RAMEND: nothing but the stack (and a heap, if
     * any) ever writes there, and crt0 does not clear it, so this equals painting at
     * boot from an .init section. */
    fw->ramend = avr->ramend;
    fw->heap_start = (uint16_t)data_symbol(&fw->syms, "__heap_start",
                                           data_symbol(&fw->syms, "_end", 0x200));
    fw->brkval_addr = data_symbol(&fw->syms, "__brkval", 0);
    for (uint32_t a = fw->heap_start; a <= fw->ramend; a++)
        avr->data[a] = STACK_PAINT;
    fw->min_sp = fw->ramend;

    if (line_init(&fw->line[0], fw, '0', cfg->radio_baud, "Serial") != 0 ||
        line_init(&fw->line[1], fw, '1', cfg->oi_baud, "Serial1") != 0) {
        set_error("pl_fw_create: simavr's atmega2560 has no UART0/UART1");
        pl_fw_destroy(fw);
        return NULL;
    }
    fw->state = PL_AVR_STATE_RUNNING;
    register_instance(fw);
    return fw;
}

size_t pl_fw_eeprom(pl_fw *fw, uint8_t *buf, size_t cap)
{
    if (fw == NULL || buf == NULL) return 0;
    size_t n = cap < (size_t)fw->avr->e2end + 1u ? cap : (size_t)fw->avr->e2end + 1u;
    avr_eeprom_desc_t d = {.ee = buf, .offset = 0, .size = (uint32_t)n};
    if (n == 0 || avr_ioctl(fw->avr, AVR_IOCTL_EEPROM_GET, &d) != 0) return 0;
    return n;
}

void pl_fw_destroy(pl_fw *fw)
{
    if (!fw)
        return;
    unregister_instance(fw);
    for (int i = 0; i < 2; i++)
        line_free(&fw->line[i]);
    if (fw->avr)
        avr_terminate(fw->avr);
    elfsym_free(&fw->syms);
    free(fw->log);
    free(fw);
}

void pl_fw_radio_rx(pl_fw *fw, const uint8_t *data, size_t len)
{
    if (fw && data)
        line_hand_in(&fw->line[0], data, len);
}

void pl_fw_oi_rx(pl_fw *fw, const uint8_t *data, size_t len)
{
    if (fw && data)
        line_hand_in(&fw->line[1], data, len);
}

size_t pl_fw_radio_tx(pl_fw *fw, uint8_t *buf, size_t cap)
{
    return fw && buf ? line_take_out(&fw->line[0], buf, cap) : 0;
}

size_t pl_fw_oi_tx(pl_fw *fw, uint8_t *buf, size_t cap)
{
    return fw && buf ? line_take_out(&fw->line[1], buf, cap) : 0;
}

/* Per instruction while a function is timed. A CALL on the ATmega2560 pushes a 3-byte
 * word address, low byte first: at entry it is at SP+1 (high) .. SP+3 (low). The call ends
 * when the pc reaches that address with the stack pointer back above it. */
static void time_function_step(pl_fw *fw, uint16_t sp)
{
    avr_t *avr = fw->avr;
    if (!fw->fn_active && avr->pc == fw->fn_pc) {
        uint32_t w = ((uint32_t)avr->data[sp + 1u] << 16) | ((uint32_t)avr->data[sp + 2u] << 8) |
                     avr->data[sp + 3u];
        fw->fn_ret = (avr_flashaddr_t)(w * 2u);
        fw->fn_sp = sp;
        fw->fn_entry = avr->cycle;
        fw->fn_active = 1;
    } else if (fw->fn_active && avr->pc == fw->fn_ret && sp == fw->fn_sp + 3u) {
        uint64_t d = avr->cycle - fw->fn_entry;
        fw->fn_active = 0;
        fw->fn_calls++;
        fw->fn_total += d;
        if (fw->fn_calls == 1 || d < fw->fn_min) fw->fn_min = d;
        if (d > fw->fn_max) fw->fn_max = d;
    }
}

void pl_fw_advance(pl_fw *fw, uint64_t until_us)
{
    if (!fw || fw->state != PL_AVR_STATE_RUNNING)
        return;
    avr_t *avr = fw->avr;
    avr_cycle_count_t target = (avr_cycle_count_t)until_us * (AVR_FREQUENCY / 1000000u);
    if (avr->cycle >= target)
        return;
    avr_cycle_timer_register(avr, target - avr->cycle, stop_timer, fw);
    line_fix_timing(&fw->line[0]);
    line_fix_timing(&fw->line[1]);
    const avr_flashaddr_t loop_pc = fw->loop_found ? fw->loop_pc : (avr_flashaddr_t)-1;
    while (avr->cycle < target) {
        int st = avr_run(avr);
        /* Per instruction: the main-loop marker and the lowest stack pointer. */
        if (avr->pc == loop_pc) {
            if (fw->loop_count > 0) {
                uint64_t d = avr->cycle - fw->loop_last_entry;
                fw->loop_cycles_last = d;
                if (d > fw->loop_cycles_max)
                    fw->loop_cycles_max = d;
            }
            fw->loop_last_entry = avr->cycle;
            fw->loop_count++;
        }
        uint16_t sp = (uint16_t)(avr->data[R_SPL_ADDR] | (avr->data[R_SPH_ADDR] << 8));
        if (sp < fw->min_sp && sp >= fw->heap_start)
            fw->min_sp = sp;
        if (fw->fn_found)
            time_function_step(fw, sp);
        if (st == cpu_Done || st == cpu_Crashed) {
            fw->state = st == cpu_Done ? PL_AVR_STATE_DONE : PL_AVR_STATE_CRASHED;
            set_error("firmware %s at cycle %llu (pc 0x%05x)",
                      st == cpu_Done ? "stopped (returned from main or slept with interrupts off)"
                                     : "crashed",
                      (unsigned long long)avr->cycle, (unsigned)avr->pc);
            break;
        }
    }
    avr_cycle_timer_cancel(avr, stop_timer, fw);
}

static int32_t painted_run(pl_fw *fw)
{
    avr_t *avr = fw->avr;
    uint32_t start = fw->heap_start;
    if (fw->brkval_addr) {
        uint32_t brk = avr->data[fw->brkval_addr] | (avr->data[fw->brkval_addr + 1] << 8);
        if (brk > start && brk <= fw->ramend)
            start = brk;
    }
    int32_t n = 0;
    for (uint32_t a = start; a <= fw->ramend && avr->data[a] == STACK_PAINT; a++)
        n++;
    return n;
}

int pl_fw_avr_stats_get(pl_fw *fw, pl_fw_avr_stats *out)
{
    if (!fw || !out)
        return -1;
    memset(out, 0, sizeof *out);
    out->cycle = fw->avr->cycle;
    out->frequency = fw->avr->frequency;
    out->state = fw->state;
    out->stack_free_bytes = painted_run(fw);
    out->stack_free_sp = (int32_t)fw->min_sp + 1 - (int32_t)fw->heap_start;
    out->heap_start = fw->heap_start;
    out->ramend = fw->ramend;
    out->loop_count = fw->loop_count;
    out->loop_cycles_max = fw->loop_cycles_max;
    out->loop_cycles_last = fw->loop_cycles_last;
    out->loop_symbol_found = fw->loop_found;
    for (int i = 0; i < 2; i++) {
        line *l = &fw->line[i];
        out->bytes_in[i] = l->bytes_in;
        out->bytes_out[i] = l->bytes_out;
        out->bytes_held[i] = l->qlen;
        out->xoff_events[i] = l->xoff_events;
        out->hw_overruns[i] = l->hw_overruns;
        out->ring_drops[i] = l->ring_addr ? (int64_t)l->ring_drops : -1;
    }
    return 0;
}

void pl_fw_avr_reset_loop_max(pl_fw *fw)
{
    if (fw)
        fw->loop_cycles_max = 0;
}

void pl_fw_avr_set_logging(pl_fw *fw, int on)
{
    if (fw)
        fw->logging = on != 0;
}

void avrsim_log(pl_fw *fw, uint64_t cycle, int uart, int dir, uint8_t byte)
{
    if (!fw->logging)
        return;
    if (fw->log_len == fw->log_cap) {
        size_t cap = fw->log_cap ? fw->log_cap * 2 : 4096;
        pl_fw_avr_event *p = realloc(fw->log, cap * sizeof *p);
        if (!p)
            return;
        fw->log = p;
        fw->log_cap = cap;
    }
    pl_fw_avr_event *e = &fw->log[fw->log_len++];
    e->cycle = cycle;
    e->uart = (uint8_t)uart;
    e->dir = (uint8_t)dir;
    e->byte = byte;
    e->pad = 0;
}

size_t pl_fw_avr_log_read(pl_fw *fw, pl_fw_avr_event *buf, size_t cap)
{
    if (!fw || !buf)
        return 0;
    size_t n = fw->log_len < cap ? fw->log_len : cap;
    memcpy(buf, fw->log, n * sizeof *buf);
    memmove(fw->log, fw->log + n, (fw->log_len - n) * sizeof *buf);
    fw->log_len -= n;
    return n;
}

int pl_fw_avr_set_loop_symbol(pl_fw *fw, const char *name)
{
    if (!fw || !name)
        return -1;
    find_loop_marker(fw, name);
    fw->loop_count = 0;
    fw->loop_cycles_max = 0;
    return fw->loop_found ? 0 : -1;
}

long pl_fw_avr_symbol(pl_fw *fw, const char *name, uint32_t *size)
{
    if (!fw || !name)
        return -1;
    const elfsym *s = elfsym_find(&fw->syms, name);
    if (!s || s->value < ELFSYM_DATA_BASE)
        return -1;
    if (size)
        *size = s->size;
    return (long)(s->value - ELFSYM_DATA_BASE);
}

int pl_fw_avr_read_ram(pl_fw *fw, uint32_t addr, uint8_t *buf, size_t len)
{
    if (!fw || !buf || addr + len > (uint32_t)fw->ramend + 1u)
        return -1;
    memcpy(buf, fw->avr->data + addr, len);
    return 0;
}

int pl_fw_avr_time_function(pl_fw *fw, const char *name)
{
    const elfsym *sym;
    if (!fw || !name) return -1;
    sym = elfsym_find(&fw->syms, name);
    /* LTO may have specialised it: "name.constprop.N", "name.lto_priv.N". */
    for (size_t i = 0; !sym && i < fw->syms.count; i++) {
        const elfsym *e = &fw->syms.items[i];
        size_t n = strlen(name);
        if (strncmp(e->name, name, n) == 0 && e->name[n] == '.') sym = e;
    }
    fw->fn_found = sym != NULL && sym->value < ELFSYM_DATA_BASE;
    fw->fn_pc = fw->fn_found ? (avr_flashaddr_t)sym->value : 0;
    fw->fn_active = 0;
    fw->fn_calls = fw->fn_total = fw->fn_min = fw->fn_max = 0;
    return fw->fn_found ? 0 : -1;
}

int pl_fw_avr_function_stats(pl_fw *fw, pl_fw_avr_fn_stats *out)
{
    if (!fw || !out) return -1;
    out->calls = fw->fn_calls;
    out->cycles_total = fw->fn_total;
    out->cycles_min = fw->fn_min;
    out->cycles_max = fw->fn_max;
    return fw->fn_found ? 0 : -1;
}
