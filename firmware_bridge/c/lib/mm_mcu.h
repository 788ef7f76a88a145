/* mm_mcu.h: the MCU side of the micromouse UART protocol (protocol/SPEC.md), portable C99.
 *
 * No dynamic allocation, no floating point, every buffer sized at compile time by the
 * MM_CFG_* macros below (override them with -D). One `mm_mcu` object holds all state.
 *
 * PORTING (what a board supplies, all in `mm_port`):
 *   tick_ms      free-running millisecond counter (wraps at 2^32; only differences are used)
 *   uart_write   offer bytes to the UART transmitter; return how many it took (0..n), never
 *                block (a DMA buffer or TX FIFO; the rest is offered again at the next poll)
 *   flash_erase  erase one program slot (0 or 1) of MM_SLOT_SIZE bytes; return 0 on success
 *   flash_write  program bytes into a slot (erased bytes only); return 0 on success
 *   flash_read   read bytes of a slot; return 0 on success
 *   motion       start one motion command (1 or 4 opcode bytes) and fill *out: its duration
 *                in ms (the library starts the next command once that time has passed), the
 *                pose after it and the walls its sensors saw there (telemetry x, y, heading,
 *                walls; the library fills "not known" before the call), and `crashed` when it
 *                drives into a wall (then `ms` is the time until it stops against the wall):
 *                the library sends error(crash) and ends the session (SPEC.md section 5,
 *                crash). A crash or another fault found later (a wheel slip, a motor fault)
 *                calls mm_motion_fault() instead: MM_ERR_CRASH, or a code from 0x40 up.
 *   halt         (optional) bring the mouse to rest now: a stop, host silence, a fault.
 *
 * Wiring:
 *   UART RX interrupt:  mm_rx_isr(&mcu, byte)      (ring of MM_CFG_RX_CAPACITY bytes; the only
 *                                                   function safe to call from an interrupt)
 *   main loop:          mm_poll(&mcu)               (parse, act, run commands, transmit)
 *   boot:               mm_init(&mcu, &port, &retained_noinit, cause)
 * The retained block (`mm_retained`, 17 bytes) must live in RAM the reset does not clear
 * (a .noinit section); the library validates it at mm_init (magic + CRC, SPEC.md section 3).
 *
 * Concurrency: mm_rx_isr writes only rx_head and the overflow counters; mm_poll reads them.
 * On a single core with 16/32-bit aligned stores this needs no lock (the indices are
 * `volatile`); on other targets wrap mm_rx_isr's callers as needed.
 */
#ifndef MM_MCU_H
#define MM_MCU_H

#include <stddef.h>
#include <stdint.h>

#include "micromouse_protocol.h"
#include "mm_frame.h"

/* ---- compile-time configuration ------------------------------------------------------- */
#ifndef MM_CFG_RX_CAPACITY
#define MM_CFG_RX_CAPACITY 512u      /* identify.rx_capacity: UART receive ring bytes */
#endif
#ifndef MM_CFG_STREAM_CAPACITY
#define MM_CFG_STREAM_CAPACITY 64u   /* identify.stream_capacity: motion commands buffered */
#endif
#ifndef MM_CFG_PROGRAM_CAPACITY
#define MM_CFG_PROGRAM_CAPACITY 4096u /* identify.program_capacity: bytes of a stored program */
#endif
#ifndef MM_CFG_TX_CAPACITY
#define MM_CFG_TX_CAPACITY 512u      /* transmit queue bytes (wire bytes of queued frames) */
#endif
#ifndef MM_CFG_TX_SLOTS
#define MM_CFG_TX_SLOTS 16u          /* frames the transmit queue holds */
#endif
#ifndef MM_CFG_FIRMWARE_VERSION
#define MM_CFG_FIRMWARE_VERSION 1u
#endif
#ifndef MM_CFG_HOST_TIMEOUT_MS
#define MM_CFG_HOST_TIMEOUT_MS MM_HOST_TIMEOUT_MS
#endif
#ifndef MM_CFG_TELEMETRY
#define MM_CFG_TELEMETRY 1           /* 0: send no telemetry frames */
#endif

/* The largest frame the MCU sends is status (31 bytes of payload). */
#define MM_TX_SLOT_BYTES 44u
/* A program slot in flash: a 16-byte header, then the program. */
#define MM_SLOT_HEADER 16u
#define MM_SLOT_SIZE (MM_SLOT_HEADER + MM_CFG_PROGRAM_CAPACITY)
/* First firmware-defined error code: 0x40..0xFF are free for mm_motion_fault(). */
#define MM_ERR_FIRMWARE_BASE 0x40u
/* telemetry.x / y / heading of a board that does not track its pose */
#define MM_POSE_UNKNOWN 0xFFu
/* telemetry.walls bits (absolute directions): a wall there, and that direction was sensed */
#define MM_WALL_N 0x01u
#define MM_WALL_E 0x02u
#define MM_WALL_S 0x04u
#define MM_WALL_W 0x08u
#define MM_SENSED_SHIFT 4u
/* telemetry.flags bit 0: the command ended against a wall */
#define MM_TELEMETRY_FLAG_CRASHED 0x01u

/* What one motion did, as the port's motion callback reports it (the telemetry record's
 * fields, SPEC.md section 4 `telemetry`). */
typedef struct mm_motion {
    uint32_t ms;                       /* duration; a crash: the time until the stop */
    uint8_t x, y;                      /* lattice half cells after it (cell centre 2c+1); MM_POSE_UNKNOWN */
    uint8_t heading;                   /* 0..7, 45-degree steps clockwise from north; MM_POSE_UNKNOWN */
    uint8_t walls;                     /* bits 0..3 wall N E S W, bits 4..7 that side sensed; 0: nothing */
    uint8_t crashed;                   /* 1: it drove into a wall and stopped there */
} mm_motion;

typedef struct mm_port {
    void *ctx;
    uint32_t (*tick_ms)(void *ctx);
    size_t (*uart_write)(void *ctx, const uint8_t *data, size_t n);
    int (*flash_erase)(void *ctx, uint8_t slot);
    int (*flash_write)(void *ctx, uint8_t slot, uint32_t offset, const uint8_t *data, size_t n);
    int (*flash_read)(void *ctx, uint8_t slot, uint32_t offset, uint8_t *data, size_t n);
    /* source: 0 stream, 1 program; index: stream index or program command index */
    void (*motion)(void *ctx, const uint8_t *command, uint8_t length, uint8_t source,
                   uint32_t index, mm_motion *out);
    void (*halt)(void *ctx);   /* may be NULL */
} mm_port;

/* The retained block, exactly its 17 wire bytes (SPEC.md section 3). */
typedef struct {
    uint8_t bytes[17];
} mm_retained;

typedef struct {
    uint8_t len;
    uint8_t msg;
    uint8_t control;
    uint8_t wire[MM_TX_SLOT_BYTES];
} mm_tx_slot;

typedef struct {
    uint8_t used;
    uint8_t seq;
    uint8_t len;                       /* body length */
    uint8_t body[MM_MAX_BODY];
} mm_held_frame;

typedef struct mm_mcu {
    const mm_port *port;
    mm_retained *retained;
    /* UART receive ring: written by mm_rx_isr only (head), read by mm_poll only (tail) */
    volatile uint8_t rx[MM_CFG_RX_CAPACITY + 1u];  /* one slot stays free: full != empty */
    volatile uint16_t rx_head;
    volatile uint16_t rx_tail;
    volatile uint8_t rx_gap;           /* bytes were dropped; a 0x00 goes in before the next */
    volatile uint32_t rx_dropped;      /* bytes dropped since the last report (ISR adds) */
    uint32_t rx_reported;
    mm_decoder decoder;
    /* session and sequencing */
    uint8_t session;
    uint8_t state;
    uint8_t expected;
    uint8_t counted_for;               /* identify.retained_session */
    uint8_t retained_session;
    uint8_t last_stop_id;
    uint8_t cause;
    uint8_t nak_armed;                 /* no nak sent within nak_holdoff_ms of last_nak */
    uint32_t last_nak;
    uint32_t last_host;
    uint32_t last_status;
    uint32_t boot_tick;
    uint32_t boot_count;
    uint32_t stamp;
    mm_held_frame held[MM_REORDER_FRAMES];
    /* stream buffer */
    uint8_t stream[MM_CFG_STREAM_CAPACITY][MM_OP_EXTENDED_SIZE];
    uint16_t stream_head;              /* next to execute */
    uint16_t stream_count;
    uint32_t received;
    uint32_t executed;
    uint32_t reported_executed;
    /* motion */
    uint8_t moving;
    uint32_t motion_start;
    uint32_t motion_ms;
    volatile uint8_t fault_code;       /* mm_motion_fault() pending (0: none) */
    uint8_t motion_source;
    uint32_t motion_index;
    /* program store: two flash slots, the valid one with the higher generation is stored */
    uint8_t active_slot;               /* 0xFF: no program stored */
    uint32_t program_gen;
    uint32_t program_length;
    uint32_t program_crc;
    uint8_t running;                   /* a stored program runs */
    uint8_t run_attended;
    uint32_t run_pc;                   /* command index */
    uint32_t run_offset;               /* byte offset of the next command */
    /* upload staging (into the other slot) */
    uint8_t staging;
    uint32_t stage_total;
    uint32_t stage_crc;                /* announced */
    uint32_t stage_fill;
    uint32_t stage_running_crc;        /* CRC of the bytes staged so far */
    /* transmit queue, arrival order; control frames leave first */
    mm_tx_slot tx[MM_CFG_TX_SLOTS];
    uint8_t tx_count;
    uint16_t tx_bytes;
    uint8_t tx_cur[MM_TX_SLOT_BYTES];  /* the frame being handed to the UART */
    uint8_t tx_cur_len;
    uint8_t tx_cur_off;
    uint32_t telemetry_dropped;
    uint32_t control_dropped;
} mm_mcu;

/* Boot: validate the retained block (a bad one is a cold boot), count the boot, read the
 * program store, queue reset_notice. cause: 0 power-on, 1 watchdog, 2 software, 3 brown-out. */
void mm_init(mm_mcu *m, const mm_port *port, mm_retained *retained, uint8_t cause);
/* UART receive interrupt: one byte into the ring (dropped and counted when it is full). */
void mm_rx_isr(mm_mcu *m, uint8_t byte);
/* Main loop: parse what the ring holds, act on it, run commands, send what is due. */
void mm_poll(mm_mcu *m);
/* The running motion failed: MM_ERR_CRASH (it hit a wall: error(crash), the session ends,
 * status), or a firmware-defined `code` >= MM_ERR_FIRMWARE_BASE (error(code) in order with
 * telemetry, then a stop). */
void mm_motion_fault(mm_mcu *m, uint8_t code);
/* The retained block's bytes for these values (SPEC.md section 3); exposed for tests. */
void mm_retained_image(uint8_t out[17], uint32_t boot_count, uint32_t executed, uint8_t session);

static inline uint8_t mm_state(const mm_mcu *m) { return m->state; }
static inline uint32_t mm_executed(const mm_mcu *m) { return m->executed; }

#endif /* MM_MCU_H */
