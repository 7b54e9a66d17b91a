/*
 * pipeless_sil — the portable firmware core (firmware/src) behind the simulator ABI
 * (pipeless_fw_abi.h), built as build/libpipeless_sil.so.
 *
 * Time: the simulator calls pl_fw_advance(until_us). Bytes handed in before an advance
 * are delivered to the core at the start of that advance (at the instance's current
 * time); then the core is stepped once per simulated millisecond up to until_us, and
 * after every step its output rings are drained into the tx queues the simulator reads.
 * No baud-rate timing is modelled here (the avrsim library does that).
 *
 * Allocation is fine here (this is the host side of the ABI); the core itself uses none.
 */
#include "pipeless_fw_abi.h"

#include <stdlib.h>
#include <string.h>

#include "pl_core.h"
#include "pl_eeprom.h"

#define QCAP 16384u
#define EE_SIZE 4096u /* the ATmega2560's EEPROM */

typedef struct {
    uint8_t buf[QCAP];
    size_t head, len; /* ring of len bytes starting at head */
} byteq;

struct pl_fw {
    pl_core core;
    uint64_t now_us;
    byteq radio_in, oi_in, radio_out, oi_out;
    uint8_t eeprom[EE_SIZE];
};

static const char *g_last_error = "";

static void q_push(byteq *q, const uint8_t *d, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (q->len == QCAP) { /* full: drop the oldest, like an overrun UART would */
            q->head = (q->head + 1u) % QCAP;
            q->len--;
        }
        q->buf[(q->head + q->len) % QCAP] = d[i];
        q->len++;
    }
}

static int q_pop(byteq *q)
{
    uint8_t b;
    if (q->len == 0u) return -1;
    b = q->buf[q->head];
    q->head = (q->head + 1u) % QCAP;
    q->len--;
    return b;
}

int pl_fw_abi_version(void)
{
    return PL_FW_ABI_VERSION;
}

const char *pl_fw_last_error(void)
{
    return g_last_error;
}

pl_fw *pl_fw_create(const pl_fw_config *cfg)
{
    pl_fw *fw;
    pl_core_config cc;
    uint8_t key[PL_KEY_LEN];
    if (cfg == NULL) {
        g_last_error = "pl_fw_create: cfg is NULL";
        return NULL;
    }
    if (cfg->oi_model != PL_OI_MODEL_CREATE1 && cfg->oi_model != PL_OI_MODEL_CREATE2) {
        g_last_error = "pl_fw_create: oi_model must be 1 (Create 1) or 2 (Create 2)";
        return NULL;
    }
    if (cfg->robot_id == 0u) {
        g_last_error = "pl_fw_create: robot_id must be 1..255";
        return NULL;
    }
    fw = (pl_fw *)calloc(1, sizeof *fw);
    if (fw == NULL) {
        g_last_error = "pl_fw_create: out of memory";
        return NULL;
    }
    memset(fw->eeprom, 0xFF, sizeof fw->eeprom);
    if (cfg->eeprom != NULL)
        memcpy(fw->eeprom, cfg->eeprom, cfg->eeprom_len < EE_SIZE ? cfg->eeprom_len : EE_SIZE);
    cc.robot_id = cfg->robot_id;
    cc.oi_model = cfg->oi_model;
    pl_eeprom_read_config(fw->eeprom, &cc, key);
    /* The instance's own id and model win over the image's (one image per robot anyway). */
    cc.robot_id = cfg->robot_id;
    cc.oi_model = cfg->oi_model;
    cc.reset_cause = 0;
    cc.entropy = 0x5EED0000UL ^ cfg->robot_id; /* deterministic: same seed, same run */
    pl_core_init(&fw->core, &cc, 0);
    g_last_error = "";
    return fw;
}

void pl_fw_destroy(pl_fw *fw)
{
    free(fw);
}

void pl_fw_radio_rx(pl_fw *fw, const uint8_t *data, size_t len)
{
    if (fw && data) q_push(&fw->radio_in, data, len);
}

void pl_fw_oi_rx(pl_fw *fw, const uint8_t *data, size_t len)
{
    if (fw && data) q_push(&fw->oi_in, data, len);
}

static void drain(pl_fw *fw)
{
    int b;
    uint8_t v, mark[PL_TS_LEN];
    if (pl_core_take_ts_mark(&fw->core, mark)) pl_eeprom_put_mark(fw->eeprom, mark);
    while ((b = pl_core_radio_tx_pop(&fw->core)) >= 0) {
        v = (uint8_t)b;
        q_push(&fw->radio_out, &v, 1);
    }
    while ((b = pl_core_oi_tx_pop(&fw->core)) >= 0) {
        v = (uint8_t)b;
        q_push(&fw->oi_out, &v, 1);
    }
}

void pl_fw_advance(pl_fw *fw, uint64_t until_us)
{
    int b;
    uint32_t now_ms;
    if (fw == NULL || until_us < fw->now_us) return;
    now_ms = (uint32_t)(fw->now_us / 1000u);
    while ((b = q_pop(&fw->oi_in)) >= 0) pl_core_oi_rx(&fw->core, (uint8_t)b, now_ms);
    while ((b = q_pop(&fw->radio_in)) >= 0) pl_core_radio_rx(&fw->core, (uint8_t)b, now_ms);
    pl_core_step(&fw->core, now_ms);
    drain(fw);
    /* One step per simulated millisecond boundary crossed. */
    while ((uint64_t)(now_ms + 1u) * 1000u <= until_us) {
        now_ms++;
        pl_core_step(&fw->core, now_ms);
        drain(fw);
    }
    fw->now_us = until_us;
}

size_t pl_fw_radio_tx(pl_fw *fw, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    int b;
    if (fw == NULL || buf == NULL) return 0;
    while (n < cap && (b = q_pop(&fw->radio_out)) >= 0) buf[n++] = (uint8_t)b;
    return n;
}

size_t pl_fw_oi_tx(pl_fw *fw, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    int b;
    if (fw == NULL || buf == NULL) return 0;
    while (n < cap && (b = q_pop(&fw->oi_out)) >= 0) buf[n++] = (uint8_t)b;
    return n;
}

size_t pl_fw_eeprom(pl_fw *fw, uint8_t *buf, size_t cap)
{
    size_t n;
    if (fw == NULL || buf == NULL) return 0;
    n = cap < EE_SIZE ? cap : EE_SIZE;
    memcpy(buf, fw->eeprom, n);
    return n;
}
