/*
 * pl_oi — the iRobot Create Open Interface, byte level: command encoding and the parser
 * for replies to 142/149 queries.
 *
 * Replies to 142 (Sensors) and 149 (Query List) are bare data bytes in request order:
 * no header, no checksum. The only way to stay aligned is to know exactly how many bytes
 * are due, to time out when they do not come, to notice bytes that come when nothing is
 * due (a long reply, the Create 2 boot banner), and to sanity-check every value. After any
 * of those the caller flushes: it waits until the line has been quiet before asking again.
 *
 * C99, no heap, no Arduino headers. Time is passed in (now_ms).
 */
#ifndef PL_OI_H
#define PL_OI_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Opcodes used by the firmware. */
#define PL_OI_OP_START 128u
#define PL_OI_OP_SAFE 131u
#define PL_OI_OP_FULL 132u
#define PL_OI_OP_DRIVE 137u
#define PL_OI_OP_SENSORS 142u
#define PL_OI_OP_DRIVE_DIRECT 145u
#define PL_OI_OP_QUERY_LIST 149u

/* OI modes (packet 35). */
#define PL_OI_MODE_OFF 0u
#define PL_OI_MODE_PASSIVE 1u
#define PL_OI_MODE_SAFE 2u
#define PL_OI_MODE_FULL 3u

/* Packet 7 bits. */
#define PL_OI_BUMP_RIGHT 0x01u
#define PL_OI_BUMP_LEFT 0x02u
#define PL_OI_DROP_RIGHT 0x04u
#define PL_OI_DROP_LEFT 0x08u
#define PL_OI_DROP_CASTER 0x10u /* Create 1 only */
#define PL_OI_BUMPS (PL_OI_BUMP_RIGHT | PL_OI_BUMP_LEFT)
#define PL_OI_DROPS (PL_OI_DROP_RIGHT | PL_OI_DROP_LEFT | PL_OI_DROP_CASTER)

#define PL_OI_MAX_SPEED 500 /* mm/s, Drive Direct argument limit */
#define PL_OI_MAX_QUERY 16  /* packet ids in one 149 query */
#define PL_OI_MAX_REPLY 40  /* data bytes of one reply */

/* Single packets the firmware reads (group packets 0..6, 100, 101 are not used). */
#define PL_OI_PKT_BUMPS 7u
#define PL_OI_PKT_DISTANCE 19u
#define PL_OI_PKT_ANGLE 20u
#define PL_OI_PKT_CHARGING_STATE 21u
#define PL_OI_PKT_VOLTAGE 22u
#define PL_OI_PKT_CURRENT 23u
#define PL_OI_PKT_TEMPERATURE 24u
#define PL_OI_PKT_CHARGE 25u
#define PL_OI_PKT_CAPACITY 26u
#define PL_OI_PKT_CLIFF_LEFT 28u
#define PL_OI_PKT_CLIFF_FRONT_LEFT 29u
#define PL_OI_PKT_CLIFF_FRONT_RIGHT 30u
#define PL_OI_PKT_CLIFF_RIGHT 31u
#define PL_OI_PKT_MODE 35u
#define PL_OI_PKT_REQ_RIGHT 41u
#define PL_OI_PKT_REQ_LEFT 42u
#define PL_OI_PKT_ENC_LEFT 43u
#define PL_OI_PKT_ENC_RIGHT 44u

/* Everything the firmware reads from the Create, decoded. A query fills only the fields
 * of the packets it asked for; `have` has bit (1 << PL_OI_F_x) set for each. */
enum {
    PL_OI_F_BUMPS = 0,
    PL_OI_F_DISTANCE,
    PL_OI_F_ANGLE,
    PL_OI_F_CHARGING_STATE,
    PL_OI_F_VOLTAGE,
    PL_OI_F_CURRENT,
    PL_OI_F_TEMPERATURE,
    PL_OI_F_CHARGE,
    PL_OI_F_CAPACITY,
    PL_OI_F_CLIFF_LEFT,
    PL_OI_F_CLIFF_FRONT_LEFT,
    PL_OI_F_CLIFF_FRONT_RIGHT,
    PL_OI_F_CLIFF_RIGHT,
    PL_OI_F_MODE,
    PL_OI_F_REQ_RIGHT,
    PL_OI_F_REQ_LEFT,
    PL_OI_F_ENC_LEFT,
    PL_OI_F_ENC_RIGHT
};

typedef struct {
    uint32_t have;          /* PL_OI_F_* bits present in this reply */
    uint8_t bumps_drops;    /* 7 */
    int16_t distance_mm;    /* 19, delta since last read */
    int16_t angle_deg;      /* 20, delta since last read */
    uint8_t charging_state; /* 21 */
    uint16_t voltage_mv;    /* 22 */
    int16_t current_ma;     /* 23 */
    int8_t temperature_c;   /* 24 */
    uint16_t charge_mah;    /* 25 */
    uint16_t capacity_mah;  /* 26 */
    uint16_t cliff[4];      /* 28..31: left, front-left, front-right, right */
    uint8_t oi_mode;        /* 35 */
    int16_t req_right_mm_s; /* 41 */
    int16_t req_left_mm_s;  /* 42 */
    uint16_t enc_left;      /* 43, cumulative, wraps (raw 16-bit pattern) */
    uint16_t enc_right;     /* 44 */
} pl_oi_sensors;

/* Data bytes of single packet id, 0 if the firmware does not know it. */
uint8_t pl_oi_packet_size(uint8_t id);

/* Command encoders: write into out (caller provides room), return the byte count. */
size_t pl_oi_cmd_start(uint8_t *out);                    /* [128] */
size_t pl_oi_cmd_mode(uint8_t *out, bool full);          /* [131] or [132] */
/* [145][right hi][right lo][left hi][left lo], each clamped to +-limit (limit itself is
 * clamped to PL_OI_MAX_SPEED). Out needs 5 bytes. */
size_t pl_oi_cmd_drive_direct(uint8_t *out, int16_t right_mm_s, int16_t left_mm_s,
                              int16_t limit);
/* [142][id] for one packet, [149][n][ids...] for several. Out needs n + 2 bytes.
 * Returns 0 if n is 0 or above PL_OI_MAX_QUERY or an id is unknown. */
size_t pl_oi_cmd_query(uint8_t *out, const uint8_t *ids, uint8_t n);

/* Clamp v to +-limit. */
int16_t pl_oi_clamp_speed(int32_t v, int16_t limit);

/* Outcome of feeding the reply parser. */
typedef enum {
    PL_OI_IDLE = 0,     /* no query outstanding (byte was stray: counted, ignored) */
    PL_OI_PENDING,      /* more bytes due */
    PL_OI_COMPLETE,     /* all bytes in; decode with pl_oi_parser_take after settling */
    PL_OI_ERR_TIMEOUT,  /* short reply: the bytes did not come in time */
    PL_OI_ERR_LONG,     /* bytes kept coming after the reply was complete */
    PL_OI_ERR_IMPLAUSIBLE, /* a value out of its physical range */
    PL_OI_ERR_STRAY     /* a byte arrived while nothing was due */
} pl_oi_status;

/* Reply parser for one outstanding query at a time. */
typedef struct {
    uint8_t ids[PL_OI_MAX_QUERY];
    uint8_t n_ids;
    uint8_t expected; /* data bytes due */
    uint8_t got;
    uint8_t buf[PL_OI_MAX_REPLY];
    bool active;       /* a query is outstanding (or complete and settling) */
    bool long_reply;   /* extra bytes arrived after completion */
    uint32_t sent_ms;  /* when the query went out */
    uint32_t last_rx_ms; /* last byte of this reply (or last stray byte) */
    uint32_t deadline_ms;
} pl_oi_parser;

void pl_oi_parser_init(pl_oi_parser *p);
/* Start expecting the reply to a query of these ids (already sent at now_ms).
 * timeout_ms counts from now_ms to the last byte. Returns false if the list is invalid. */
bool pl_oi_parser_begin(pl_oi_parser *p, const uint8_t *ids, uint8_t n, uint32_t now_ms,
                        uint32_t timeout_ms);
/* Feed one received byte. Returns PL_OI_PENDING / PL_OI_COMPLETE while a query is
 * outstanding, PL_OI_ERR_LONG for a byte after completion, PL_OI_ERR_STRAY when
 * nothing is due. */
pl_oi_status pl_oi_parser_push(pl_oi_parser *p, uint8_t byte, uint32_t now_ms);
/* Called regularly. Returns:
 *   PL_OI_PENDING      still waiting (or settling)
 *   PL_OI_ERR_TIMEOUT  the reply did not complete by the deadline (parser goes idle)
 *   PL_OI_ERR_LONG     the reply was followed by extra bytes (parser goes idle)
 *   PL_OI_COMPLETE     the reply is complete and the line stayed quiet for settle_ms:
 *                      call pl_oi_parser_take now
 *   PL_OI_IDLE         nothing outstanding */
pl_oi_status pl_oi_parser_poll(pl_oi_parser *p, uint32_t now_ms, uint32_t settle_ms);
/* Decode a complete reply into s (fields not asked for are left unchanged; s->have is
 * set to what this reply had). PL_OI_COMPLETE or PL_OI_ERR_IMPLAUSIBLE (s unchanged).
 * The parser goes idle either way. */
pl_oi_status pl_oi_parser_take(pl_oi_parser *p, pl_oi_sensors *s);
/* True when the line has been quiet (no byte) for quiet_ms and no query is outstanding:
 * safe to send the next query. */
bool pl_oi_parser_line_quiet(const pl_oi_parser *p, uint32_t now_ms, uint32_t quiet_ms);

/* Decode len bytes laid out as the replies to ids into s, with plausibility checks.
 * Used by the parser; public for tests and the fuzzer. Returns false (s unchanged) if
 * the length does not match or a value is implausible. */
bool pl_oi_decode(const uint8_t *ids, uint8_t n, const uint8_t *data, uint8_t len,
                  pl_oi_sensors *s);

#ifdef __cplusplus
}
#endif
#endif
