/*
 * pipeless AGV firmware — Arduino Mega (ATmega2560) board glue, nothing else.
 *
 *   Serial  (UART0) radio (XBee), host protocol, 57600 baud
 *   Serial1 (UART1) iRobot Create Open Interface: 57600 (Create 1) / 115200 (Create 2)
 *
 * Everything else is the portable core in firmware/src (pl_core.h).
 *
 * Robot id and OI model: EEPROM bytes 0..2 = [0xA5][robot id][oi model 1|2] if set (so one
 * image serves every robot, and the simavr harness can configure it), else the build-time
 * defaults: make firmware ROBOT_ID=2 OI_MODEL=2. The signing key and the timestamp
 * high-water mark follow (pl_eeprom.h; written by `pipeless agv key` / make flash KEY_FILE=).
 *
 * Hardware watchdog: enabled at the end of setup() with PL_WDT_PERIOD, fed once per pass of
 * loop() and nowhere else, so a loop() that hangs (a bug, a stuck peripheral) resets the
 * MCU. After any reset the core starts the OI again (Start, then Safe), which stops the
 * Create's wheels, and reports the reset cause (MCUSR: WDRF = 0x08) in its BOOT event.
 * (A Mega 2560 needs a bootloader that turns the watchdog off after a watchdog reset, as
 * current stk500v2 bootloaders do; with some early ones the board resets forever.)
 */
#include <Arduino.h>
#include <avr/eeprom.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <string.h>

#include "pl_core.h"
#include "pl_eeprom.h"

#ifndef PL_ROBOT_ID
#define PL_ROBOT_ID 1
#endif
#ifndef PL_OI_MODEL
#define PL_OI_MODEL PL_OI_MODEL_CREATE1
#endif

/* Well inside the link watchdog (WATCHDOG_MS, 250 ms by default); a healthy pass of loop()
 * takes well under a millisecond unkeyed and a few signature computations (each a few ms,
 * `pipeless bench firmware`) keyed, and it sleeps at most until the 1 ms timer tick. */
#define PL_WDT_PERIOD WDTO_120MS

static pl_core core;
static uint8_t ee_img[PL_EE_LEN]; /* the EEPROM record as read at boot, marks updated */
static uint8_t ee_at, ee_left;    /* mark slot bytes still to write, from ee_at */

/* One EEPROM byte per loop while a new mark is pending: a write takes 3.4 ms in the
 * background, and waiting for eight of them would stall the radio for 27 ms. */
static void store_mark(void)
{
    uint8_t mark[PL_TS_LEN];
    if (ee_left == 0u && pl_core_take_ts_mark(&core, mark)) {
        ee_at = pl_eeprom_put_mark(ee_img, mark);
        ee_left = PL_EE_SLOT_LEN;
    }
    if (ee_left > 0u && eeprom_is_ready()) {
        eeprom_write_byte((uint8_t *)(uintptr_t)ee_at, ee_img[ee_at]);
        ee_at++;
        ee_left--;
    }
}

/* MCUSR as the reset left it. Saved and cleared, and the watchdog turned off, before the C
 * start-up runs: after a watchdog reset the watchdog stays on (WDRF forces WDE) at its
 * shortest period, 16 ms, which the start-up and the Arduino core's init() would outlast,
 * resetting the MCU forever. (.noinit: the start-up clearing .bss comes later.) */
static uint8_t reset_flags __attribute__((section(".noinit")));
void early_boot(void) __attribute__((naked, used, section(".init3")));
void early_boot(void)
{
    reset_flags = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

#ifdef PL_TEST_HANG_AFTER_DRIVING_MS
/* Test images only (make firmware-hangtest): once the wheels have been driven this long,
 * loop() hangs for good, as a firmware bug would, with interrupts still running. The
 * watchdog must reset the MCU and the robot must come back with its wheels stopped. */
static void test_hang_if_driving(uint32_t now)
{
    static uint32_t driving_since;
    if (core.cmd_left == 0 && core.cmd_right == 0) {
        driving_since = 0;
    } else if (driving_since == 0) {
        driving_since = now | 1u;
    } else if (now - driving_since >= PL_TEST_HANG_AFTER_DRIVING_MS) {
        for (;;) {
        }
    }
}
#endif

void setup()
{
    pl_core_config cfg;
    uint8_t key[PL_KEY_LEN]; /* only until pl_core_init has derived its key states */
    cfg.robot_id = PL_ROBOT_ID;
    cfg.oi_model = PL_OI_MODEL;
    eeprom_read_block(ee_img, (const void *)0, PL_EE_LEN);
    pl_eeprom_read_config(ee_img, &cfg, key);
    cfg.reset_cause = reset_flags; /* why we restarted, reported in the BOOT event */
    /* Seed of the session ids: the floating analog input's noise and the boot time. The
     * arrival times of radio bytes keep stirring the pool (loop()). */
    cfg.entropy = ((uint32_t)analogRead(A0) << 16) ^ (uint32_t)analogRead(A1) ^ micros();
    Serial.begin(57600);
    Serial1.begin(cfg.oi_model == PL_OI_MODEL_CREATE2 ? 115200UL : 57600UL);
    pl_core_init(&core, &cfg, millis());
    memset(key, 0, sizeof key);
    wdt_enable(PL_WDT_PERIOD);
}

void loop()
{
    uint32_t now = millis();
    if (Serial.available() > 0) pl_core_add_entropy(&core, micros());
    while (Serial.available() > 0) pl_core_radio_rx(&core, (uint8_t)Serial.read(), now);
    while (Serial1.available() > 0) pl_core_oi_rx(&core, (uint8_t)Serial1.read(), now);
    pl_core_step(&core, now);
    store_mark();
    wdt_reset(); /* the one place the watchdog is fed: this pass of loop() got through */
#ifdef PL_TEST_HANG_AFTER_DRIVING_MS
    test_hang_if_driving(now);
#endif
    /* Drain without blocking: only what the UART buffers can take now. */
    while (Serial.availableForWrite() > 0) {
        int b = pl_core_radio_tx_pop(&core);
        if (b < 0) break;
        Serial.write((uint8_t)b);
    }
    while (Serial1.availableForWrite() > 0) {
        int b = pl_core_oi_tx_pop(&core);
        if (b < 0) break;
        Serial1.write((uint8_t)b);
    }
    /* Idle until the next interrupt: UART RX/TX or the timer0 overflow behind millis()
     * (every 1.024 ms), so the core still steps every millisecond. Saves power on the robot
     * and most of the emulation cost under simavr. */
    set_sleep_mode(SLEEP_MODE_IDLE);
    sleep_mode();
}
