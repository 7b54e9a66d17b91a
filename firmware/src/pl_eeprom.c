/* The EEPROM layout; see pl_eeprom.h. */
#include "pl_eeprom.h"

/* The mark in slot `at`, if its CRC holds. */
static bool slot_valid(const uint8_t *img, uint8_t at)
{
    return pl_get_u16(img + at + PL_TS_LEN) == pl_crc16(img + at, PL_TS_LEN);
}

/* Offset of the slot holding the newest valid mark, 0 when neither is valid. */
static uint8_t newest_slot(const uint8_t *img)
{
    const uint8_t a = PL_EE_MARK_AT, b = PL_EE_MARK_AT + PL_EE_SLOT_LEN;
    bool va = slot_valid(img, a), vb = slot_valid(img, b);
    if (va && vb) return pl_ts_cmp(img + a, img + b) >= 0 ? a : b;
    return va ? a : (vb ? b : 0u);
}

void pl_eeprom_read_config(const uint8_t img[PL_EE_LEN], pl_core_config *cfg,
                           uint8_t key_buf[PL_KEY_LEN])
{
    uint8_t i, at;
    if (img[0] == PL_EE_ID_MAGIC) {
        if (img[1] != 0u && img[1] != 0xFFu) cfg->robot_id = img[1];
        if (img[2] == PL_OI_MODEL_CREATE1 || img[2] == PL_OI_MODEL_CREATE2) cfg->oi_model = img[2];
    }
    cfg->key = 0;
    for (i = 0; i < PL_TS_LEN; i++) cfg->ts_mark[i] = 0;
    if (img[3] != PL_EE_KEY_MAGIC ||
        pl_get_u16(img + PL_EE_CRC_AT) != pl_crc16(img + 3u, PL_EE_CRC_AT - 3u))
        return;
    for (i = 0; i < PL_KEY_LEN; i++) key_buf[i] = img[PL_EE_KEY_AT + i];
    cfg->key = key_buf;
    at = newest_slot(img);
    if (at != 0u)
        for (i = 0; i < PL_TS_LEN; i++) cfg->ts_mark[i] = img[at + i];
}

uint8_t pl_eeprom_put_mark(uint8_t img[PL_EE_LEN], const uint8_t mark[PL_TS_LEN])
{
    uint8_t at = newest_slot(img) == PL_EE_MARK_AT ? PL_EE_MARK_AT + PL_EE_SLOT_LEN
                                                   : PL_EE_MARK_AT;
    uint8_t i;
    for (i = 0; i < PL_TS_LEN; i++) img[at + i] = mark[i];
    pl_put_u16(img + at + PL_TS_LEN, pl_crc16(img + at, PL_TS_LEN));
    return at;
}
