/* ANAT joint drive firmware: one ATmega16 per joint (firmware/README.md).
 *
 * Each tick (the hub's SYNC, or Timer2 when the hub is silent): sample the encoder, the
 * velocity (counts over the tick) and the current; queue them for the hub's SPI
 * exchange. Each exchange brings the hub's command for this joint: with ENABLE its
 * torque is applied at once; without it, or with none for ANAT_TIMEOUT_TICKS, the
 * drive holds the robot on its own (`hold`: a PD at the encoder position where the
 * torque stopped, the last applied torque as feed-forward; at power-up the gravity
 * table's). The torque becomes a duty cycle through the firmware's half of the actuator
 * chain: duty = (R tau / (k_t G) + k_e G w) / V_s, quantized to the PWM's levels.
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <math.h>
#include <string.h>

#include "board.h"
#include "drive_table.h"
#include "proto.h"

#define TICKS_PER_S (1000000UL / ANAT_PERIOD_US)
#define REACTION_HOLD 0
#define REACTION_ZERO 1
#ifndef ON_COMMAND_LOSS
#define ON_COMMAND_LOSS REACTION_HOLD
#endif

static const drive_t DRIVES[ANAT_JOINTS] PROGMEM = ANAT_DRIVES;
static drive_t drive; /* this joint's row, copied at boot */
static uint8_t slot; /* the joint index, from the strap */

/* The encoder, x4: the count and the last (A, B) levels; transitions by table. */
volatile int32_t enc_count; /* [counts] (the harness reads it by name) */
static volatile uint8_t enc_ab;
static volatile uint8_t enc_errors;
/* QDEC[old * 4 + new] for (A, B) = bit 0, bit 1: forward 0 -> 1 -> 3 -> 2 -> 0; the
 * impossible steps 0 <-> 3 and 1 <-> 2 (an edge lost) count 0 and an encoder error. */
static const int8_t QDEC[16] = {0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0};

/* Edge timestamps: Timer0 free-running at F_CPU / 8 (0.5 us), its overflows counted. */
#define STAMP_HZ (ANAT_F_CPU / 8)
static volatile uint16_t stamp_high;
static volatile uint32_t edge_stamp; /* when the last edge came */

/* Now, in stamp units; with interrupts off (an overflow not yet counted is added). */
static inline uint32_t stamp_now(void)
{
    uint8_t low = TCNT0;
    uint16_t high = stamp_high;
    if ((TIFR & _BV(TOV0)) && low < 128)
        high++;
    return ((uint32_t)high << 8) | low;
}

/* The tick's samples (written by the tick's ISR, read by the main loop). */
static volatile int32_t tick_count; /* [counts] at the tick */
static volatile int32_t tick_delta; /* [counts] over the last tick */
static volatile uint32_t tick_edge, tick_stamp; /* the last edge's and the tick's stamps */
/* The velocity the drive uses [counts/s]: counts between the last edges of two ticks over
 * the time between those edges (the M/T method, 0.5 us resolution), not counts over the
 * tick (one count a tick is 15 mrad/s on a module, and through the back-EMF, k_e G / R,
 * 0.3 N.m of torque error). */
static float rate;
static int32_t rate_count; /* [counts] at the edge the estimate started from */
static uint32_t rate_edge; /* its stamp */
/* The reported velocity [ANAT_VELOCITY_LSB] per count a tick, and the largest count a
 * tick that fits its i16. */
#define VELOCITY_PER_DELTA ((int16_t)(TICKS_PER_S / ANAT_VELOCITY_LSB))
#define MAX_DELTA ((int16_t)(32767 / VELOCITY_PER_DELTA))
static volatile int16_t current_ma; /* [mA] the last conversion */
static int32_t previous; /* [counts] at the last tick */
static volatile uint8_t ticked, synced, converted;
static volatile uint16_t adc_raw; /* the last conversion */

/* The SPI exchange: the reply queued at SYNC, the command as it comes in. */
/* (shared with the SPI interrupt in joint_isr.S) */
uint8_t spi_tx[SPI_FRAME];
uint8_t spi_rx[SPI_FRAME];
volatile uint8_t spi_index, spi_done;
volatile uint8_t spi_next; /* the byte the SPI interrupt puts into SPDR first */

/* The drive's state. */
volatile uint8_t status; /* JS_* (the harness reads it by name) */
static int32_t tau_command; /* [torque LSB] the hub's, while enabled */
static int32_t tau_applied; /* [torque LSB] the last torque put out */
static uint8_t ever_applied;
static int32_t q_hold; /* [counts] */
static float hold_ff; /* [torque LSB] */
static uint16_t since_command; /* ticks since the last valid exchange */

static void pwm_set(int16_t levels)
{
    if (levels == 0) {
        TCCR1A &= (uint8_t)~_BV(COM1A1); /* the pin low: the bridge off */
        return;
    }
    if (levels < 0) {
        PORTC |= _BV(J_DIR_BIT);
        levels = (int16_t)-levels;
    } else {
        PORTC &= (uint8_t)~_BV(J_DIR_BIT);
    }
    OCR1A = (uint16_t)(levels - 1); /* high for OCR1A + 1 of TOP + 1 cycles */
    TCCR1A |= _BV(COM1A1);
}

/* tau [torque LSB] at the measured rate [counts/s] -> the H-bridge. */
static void drive_torque(float tau)
{
    float limit = (float)drive.effort_limit;
    if (tau > limit)
        tau = limit;
    else if (tau < -limit)
        tau = -limit;
    tau_applied = (int32_t)lrintf(tau);
    ever_applied = 1;
    float levels = tau * drive.duty_per_torque;
    if (levels > ANAT_PWM_LEVELS)
        levels = ANAT_PWM_LEVELS;
    else if (levels < -ANAT_PWM_LEVELS)
        levels = -ANAT_PWM_LEVELS;
    pwm_set((int16_t)lrintf(levels));
}

/* The command-loss reaction for one tick. */
static void react(void)
{
    if (!(status & JS_HOLDING)) {
        status |= JS_HOLDING;
        q_hold = tick_count;
        hold_ff = ever_applied ? (float)tau_applied : (float)drive.gravity;
    }
#if ON_COMMAND_LOSS == REACTION_ZERO
    drive_torque(0.0f);
#else
    drive_torque(hold_ff + drive.hold_kp * (float)(q_hold - tick_count)
                 - drive.hold_kd * rate);
#endif
}

/* The tick's samples: the encoder and its change over the period (cheap: this runs in
 * the SYNC interrupt, before the hub clocks the reply out, SPI_SYNC_US later). */
static inline void sample(void)
{
    int32_t count = enc_count; /* in an ISR: the encoder's cannot interrupt */
    tick_delta = count - previous;
    previous = count;
    tick_count = count;
    tick_edge = edge_stamp;
    tick_stamp = stamp_now();
    ticked = 1;
}

/* The reply to the next exchange, after its status byte: this tick's samples, ready long
 * before the hub clocks byte 1. */
static inline void queue_reply(void)
{
    int32_t delta = tick_delta;
    int16_t steps = delta > MAX_DELTA ? MAX_DELTA : delta < -MAX_DELTA ? -MAX_DELTA : (int16_t)delta;
    put_u32(spi_tx + 1, (uint32_t)tick_count);
    put_u16(spi_tx + 5, (uint16_t)(int16_t)(steps * VELOCITY_PER_DELTA));
    put_u16(spi_tx + 7, (uint16_t)current_ma);
    spi_tx[SPI_STATE_CRC] = crc8(spi_tx, SPI_STATE_CRC);
    spi_next = spi_tx[1];
}

ISR(TIMER0_OVF_vect)
{
    stamp_high++;
}

/* Both lines changed since the last edge's interrupt (it ran late: the edges came closer
 * than its latency): two counts, in the direction of the last single step; only with no
 * step yet is it an encoder fault. */
static volatile int8_t enc_direction;

ISR(INT0_vect)
{
    uint8_t ab = (uint8_t)((PIND >> J_ENC_A_BIT) & 3);
    uint8_t at = (uint8_t)((enc_ab << 2) | ab);
    int8_t step = QDEC[at];
    if (step) {
        enc_count += step;
        enc_direction = step;
        edge_stamp = stamp_now();
    } else if (at == 3 || at == 6 || at == 9 || at == 12) {
        if (enc_direction) {
            enc_count += 2 * enc_direction;
            edge_stamp = stamp_now();
        } else {
            enc_errors++;
        }
    }
    enc_ab = ab;
}
ISR(INT1_vect, ISR_ALIASOF(INT0_vect));

ISR(INT2_vect) /* SYNC: the hub's tick */
{
    sample(); /* with interrupts off: the samples of one instant */
    synced = 1;
    spi_tx[0] = status;
    SPDR = status;
    spi_index = 0;
    /* The reply's rest takes 20 us: the encoder's edges (18 us apart at 50k counts/s)
     * must not wait for it, so the interrupts are on again meanwhile (the hub clocks
     * byte 0 36 us after SYNC, byte 1 12 us later). */
    sei();
    queue_reply();
}

ISR(TIMER2_COMP_vect) /* the local tick, when the hub's SYNC stopped */
{
    if (synced) {
        synced = 0;
        return;
    }
    sample();
}

/* SPI_STC_vect is in joint_isr.S: it reloads SPDR within 12 cycles. */

ISR(ADC_vect)
{
    adc_raw = ADCW;
    converted = 1;
}

static void on_exchange(void)
{
    if (crc8(spi_rx, SPI_CMD_CRC) != spi_rx[SPI_CMD_CRC])
        return; /* a garbled exchange is no command: the timeout runs on */
    since_command = 0;
    status &= (uint8_t)~JS_WATCHDOG;
    uint8_t flags = spi_rx[0];
    if ((flags & F_ENABLE) && !(flags & F_ESTOP)) {
        tau_command = (int32_t)get_u32(spi_rx + 1);
        status = (uint8_t)((status | JS_ENABLED) & ~JS_HOLDING);
        drive_torque((float)tau_command);
    } else {
        status &= (uint8_t)~JS_ENABLED;
    }
}

/* The M/T velocity at this tick: the counts since rate_count over the time between their
 * edges; with no edge since, at most one count over the time since the last. */
static void estimate_rate(void)
{
    cli();
    int32_t count = tick_count;
    uint32_t edge = tick_edge, now = tick_stamp;
    sei();
    int32_t counts = count - rate_count;
    uint32_t since = now - rate_edge;
    if (counts != 0 && edge != rate_edge) {
        rate = (float)counts * (float)STAMP_HZ / (float)(uint32_t)(edge - rate_edge);
        rate_count = count;
        rate_edge = edge;
    } else if (since > STAMP_HZ / 50) { /* no edge for 20 ms: at rest */
        rate = 0.0f;
    } else {
        float bound = (float)STAMP_HZ / (float)since;
        if (rate > bound)
            rate = bound;
        else if (rate < -bound)
            rate = -bound;
    }
}

static void on_tick(void)
{
    ADCSRA |= _BV(ADSC); /* the current, for the next tick */
    estimate_rate();
    if (enc_errors)
        status |= JS_FAULT;
    if (since_command < 0xFFFF)
        since_command++;
    if ((status & JS_ENABLED) && since_command >= ANAT_TIMEOUT_TICKS) {
        status = (uint8_t)((status & ~JS_ENABLED) | JS_WATCHDOG);
    }
    if (!(status & JS_ENABLED))
        react();
    else
        drive_torque((float)tau_command); /* the back-EMF term follows the velocity */
}

static void setup(void)
{
    slot = (uint8_t)((PINC >> J_SLOT_SHIFT) & 7);
    if (slot >= ANAT_JOINTS)
        slot = 0; /* a bad strap: the carriage's table holds the most, and says so */
    memcpy_P(&drive, &DRIVES[slot], sizeof drive);
    /* The count at power-up: EEPROM word 0 (a homing run writes it; blank = 0). */
    uint32_t home = eeprom_read_dword((const uint32_t *)0);
    enc_count = home == 0xFFFFFFFFUL ? 0 : (int32_t)home;
    enc_ab = (uint8_t)((PIND >> J_ENC_A_BIT) & 3);

    DDRC |= _BV(J_DIR_BIT);
    DDRD |= _BV(J_PWM_BIT);
    /* Timer1: fast PWM, TOP = ICR1 (mode 14), no prescaler: 16 MHz / 800 = 20 kHz. */
    ICR1 = ANAT_PWM_LEVELS - 1;
    TCCR1A = _BV(WGM11);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10);
    /* Timer2: CTC at 1 kHz (16 MHz / 64 / 250), the local tick. */
    OCR2 = (uint8_t)(ANAT_F_CPU / 64 / TICKS_PER_S - 1);
    TCCR2 = _BV(WGM21) | _BV(CS22);
    TIMSK |= _BV(OCIE2);
    /* Encoder on INT0/INT1, any edge; SYNC on INT2, falling edge. */
    MCUCR |= _BV(ISC00) | _BV(ISC10);
    MCUCSR &= (uint8_t)~_BV(ISC2);
    GICR |= _BV(INT0) | _BV(INT1) | _BV(INT2);
    /* ADC0 against AVCC, /128 (125 kHz), interrupt on completion. */
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    /* SPI slave, mode 0, interrupt per byte; MISO out. */
    DDRB |= _BV(PB6);
    SPCR = _BV(SPIE) | _BV(SPE);
    tick_count = previous = rate_count = enc_count;
    /* Timer0: free-running at F_CPU / 8, the edges' timestamps. */
    TCCR0 = _BV(CS01);
    TIMSK |= _BV(TOIE0);
    pwm_set(0);
}

int main(void)
{
    setup();
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();
    for (;;) {
        cli();
        if (!ticked && !spi_done && !converted) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
            continue;
        }
        uint8_t tick = ticked, exchange = spi_done, adc = converted;
        ticked = spi_done = converted = 0;
        sei();
        if (adc) /* [mA] for the next reply */
            current_ma = (int16_t)lrintf((float)((int16_t)adc_raw - 512) * drive.ma_per_adc);
        if (tick)
            on_tick();
        if (exchange)
            on_exchange();
    }
}
