/* ANAT hub firmware: the PC's UART on one side, the joints' SPI on the other.
 *
 * PROTOCOL.md over the UART at 1 Mbaud: the handshake (HELLO -> IDENT), COMMAND,
 * HEARTBEAT, RESET, the NAKs, the watchdog (no valid COMMAND for ANAT_TIMEOUT_TICKS:
 * WATCHDOG and one FAULT 4; released by a COMMAND with ENABLE) and the latched e-stop.
 * Each tick (Timer2, 1 kHz): SYNC to the joints, one SPI exchange per joint (the
 * command out, the readings sampled at SYNC back), then one STATE of every joint
 * streamed to the PC on the hub's own clock; the host never waits for a reply.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>

#include "board.h"
#include "drive_table.h"
#include "hub_shared.h"
#include "proto.h"

#define N ANAT_JOINTS
/* Kept a function of its own, so that a profile (anat_firmware_sim --profile) names it;
 * each runs at most once a frame or a tick, so the call costs nothing that counts. */
#define NAMED __attribute__((noinline))
#define SPI_LINK_LOST 3 /* bad replies in a row: the joint's link is lost (FAULT 3) */

static const drive_t DRIVES[N] PROGMEM = ANAT_DRIVES;

/* The UART: a ring each way (the interrupts in hub_isr.S use these names). */
volatile uint8_t rx_ring[RX_SIZE];
volatile uint8_t rx_head, rx_tail;
uint8_t tx_ring[TX_SIZE];
volatile uint8_t tx_head, tx_tail;
volatile uint16_t rx_overflows, states_dropped; /* counters, for a debugger */

/* The frame being received, decoded as its bytes come (COBS: block_left bytes of the
 * block remain), and the payload of the one being sent. */
static uint8_t frame[PROTO_MAX_PAYLOAD];
static uint8_t frame_len, block_left, rx_flags;
#define RX_STARTED 0x01 /* a byte came since the last delimiter */
#define RX_ZERO_DUE 0x02 /* the block ended short of 254 bytes: a zero before the next */
#define RX_DISCARDING 0x04 /* over PROTO_MAX_PAYLOAD: up to the next delimiter */
static uint8_t payload[PROTO_MAX_PAYLOAD];
static uint8_t seq; /* of the frames sent */

/* The session. */
static uint8_t ready, enabled, estop, watchdog, faults;
static uint8_t command_seq, applied_seq;
static int32_t torque[N]; /* [torque LSB] of the last COMMAND */
static volatile uint32_t ticks; /* counted by the tick's interrupt */
static uint32_t last_command_tick;
static uint8_t commanded; /* a COMMAND came since power-up */

/* The SPI pass of a tick: what goes to each joint, what came back. */
/* What goes to each joint, then what came back (spi_rx): one array, so that the pass's
 * interrupt stores a reply byte at a fixed displacement from the command byte. */
uint8_t spi_tx[2 * N * SPI_FRAME];
#define spi_rx (spi_tx + N * SPI_FRAME)
volatile uint8_t spi_k, spi_left, spi_ss, spi_wait, spi_busy;
volatile uint32_t pass_tick; /* the tick whose SYNC the running pass follows */
volatile uint8_t pass_seq; /* the command seq the pass carries */
static volatile uint8_t spi_tx_seq; /* the command seq spi_tx holds */
static uint8_t commands_changed; /* spi_tx is to be rebuilt once the pass is over */
volatile uint32_t done_tick; /* the tick of the last pass that ended */
volatile uint8_t done_seq;
static uint32_t sent_tick; /* the tick of the last STATE queued */
static uint8_t sent_any;
volatile uint16_t pass_overruns; /* ticks that found the last pass running */
static uint8_t exchange_seq;
static uint8_t bad_replies[N];
static uint8_t known_counts[N]; /* a good count came from joint j */
/* [counts] the most a joint moves in a tick: 8192 counts a ms is 20 m/s on the carriage,
 * 126 rad/s on a module. */
#define MAX_COUNT_STEP 8192
/* Each joint's last good readings as the STATE carries them (count i32, velocity i16,
 * current i16, little endian): bytes 1-8 of its reply, copied as they came. */
#define READINGS 8
static uint8_t readings[N][READINGS];
volatile uint8_t work; /* W_* of hub_shared.h */

/* The tick: SYNC (the joints sample now), then the pass, paced by Timer1. */
ISR(TIMER2_COMP_vect)
{
    ticks++;
    work |= W_TICK;
    if (spi_busy) {
        pass_overruns++; /* the last pass has not ended: this tick's is skipped */
        return;
    }
    pass_tick = ticks;
    pass_seq = spi_tx_seq;
    UCSRB &= (uint8_t)~(_BV(RXCIE) | _BV(UDRIE)); /* Timer1 polls the UART meanwhile */
    PORTB &= (uint8_t)~_BV(H_SYNC_BIT);
    spi_wait = SPI_SYNC_US / SPI_BYTE_US;
    spi_busy = 1;
    PORTB |= _BV(H_SYNC_BIT);
    if (!(TIMSK & _BV(OCIE1A))) {
        TCNT1 = 0;
        TIFR = _BV(OCF1A);
        TIMSK |= _BV(OCIE1A);
    }
}

static uint32_t now_ticks(void)
{
    cli();
    uint32_t t = ticks;
    sei();
    return t;
}

/* Queue a frame of len payload bytes (type, seq, body: the CRC is added), COBS-encoded
 * straight into the transmit ring; 0: no room (the frame is not sent). */
static uint8_t send_payload(uint8_t len)
{
    put_u16(payload + len, crc16(payload, len));
    len += 2;
    uint8_t head = tx_head;
    if ((uint8_t)(head - tx_tail) > (uint8_t)(TX_SIZE - 1 - PROTO_MAX_FRAME))
        return 0;
    uint8_t code_at = head++, code = 1;
    for (uint8_t i = 0; i < len; i++) {
        uint8_t b = payload[i];
        if (b) {
            tx_ring[head++] = b;
            code++;
        } else {
            tx_ring[code_at] = code;
            code_at = head++;
            code = 1;
        }
    }
    tx_ring[code_at] = code;
    tx_ring[head++] = 0;
    tx_head = head; /* a payload is under 254 bytes: no code byte of 0xFF is needed */
    seq++;
    cli();
    if (!spi_busy)
        UCSRB |= _BV(UDRIE); /* hub_isr.S sends it (during a pass, Timer1 does) */
    sei();
    return 1;
}

static void send_nak(uint8_t reason, uint8_t about_seq, uint8_t about_type)
{
    payload[0] = T_NAK;
    payload[1] = seq;
    payload[2] = reason;
    payload[3] = about_seq;
    payload[4] = about_type;
    send_payload(5);
}

static void send_fault(uint8_t code, uint8_t joint, int16_t value)
{
    payload[0] = T_FAULT;
    payload[1] = seq;
    payload[2] = code;
    payload[3] = joint;
    put_u16(payload + 4, (uint16_t)value);
    send_payload(6);
}

static void send_ident(void)
{
    uint8_t *p = payload;
    *p++ = T_IDENT;
    *p++ = seq;
    *p++ = PROTO_VERSION;
    *p++ = N;
    put_u32(p, ANAT_FIRMWARE_ID);
    put_u16(p + 4, ANAT_PERIOD_US);
    p += 6;
    for (uint8_t j = 0; j < N; j++) {
        *p++ = pgm_read_byte(&DRIVES[j].prismatic);
        put_u32(p, pgm_read_dword(&DRIVES[j].counts_per_unit));
        put_u16(p + 4, pgm_read_word(&DRIVES[j].torque_lsb));
        put_u16(p + 6, ANAT_CURRENT_LSB);
        put_u16(p + 8, ANAT_VELOCITY_LSB);
        p += 10;
    }
    send_payload((uint8_t)(p - payload));
}

NAMED static void send_state(void)
{
    uint8_t *p = payload;
    *p++ = T_STATE;
    *p++ = seq;
    *p++ = applied_seq;
    cli();
    uint32_t tick = done_tick;
    sei();
    if (tick == sent_tick && sent_any)
        return; /* this pass's STATE went out already: never the same tick twice */
    sent_tick = tick;
    sent_any = 1;
    put_u32(p, tick);
    p += 4;
    *p++ = (uint8_t)((enabled ? ST_ENABLED : 0) | (estop ? ST_ESTOP : 0)
                     | (watchdog ? ST_WATCHDOG : 0) | (faults ? ST_FAULT : 0));
    *p++ = faults;
    memcpy(p, readings, sizeof readings);
    p += sizeof readings;
    if (!send_payload((uint8_t)(p - payload)))
        states_dropped++; /* the UART is still busy with the last one */
}

static void build_commands(void);

/* A host frame's type is refused before the handshake unless it is one of these. */
static uint8_t known_before_handshake(uint8_t type)
{
    return type == T_HELLO || type == T_IDENT || type == T_HEARTBEAT || type == T_RESET
           || type == T_FAULT || type == T_NAK;
}

/* A decoded frame of plen bytes (type .. CRC), or -1 when its COBS was broken. */
NAMED static void on_frame(uint8_t *buf, int16_t plen)
{
    if (plen < 4) {
        send_nak(NAK_LENGTH, 0, 0); /* not COBS, or too short for a header and a CRC */
        return;
    }
    if (crc16(buf, (uint8_t)(plen - 2)) != get_u16(buf + plen - 2)) {
        send_nak(NAK_CRC, 0, 0); /* its seq and type are not to be trusted */
        return;
    }
    uint8_t type = buf[0], fseq = buf[1], blen = (uint8_t)(plen - 4);
    uint8_t *body = buf + 2;
    int16_t size;
    if (type == T_IDENT && blen >= 8) {
        if (body[1] < 1 || body[1] > PROTO_MAX_JOINTS) {
            send_nak(NAK_LENGTH, fseq, type);
            return;
        }
        size = proto_body_size(type, body[1]);
    } else {
        if (!ready && !known_before_handshake(type)) {
            send_nak(NAK_NOT_READY, fseq, type);
            return;
        }
        size = proto_body_size(type, ready ? N : 0);
    }
    if (size < 0) {
        send_nak(NAK_TYPE, fseq, type);
        return;
    }
    if (blen != size) {
        send_nak(NAK_LENGTH, fseq, type);
        return;
    }
    if (type == T_HELLO) {
        if (body[0] != PROTO_VERSION) {
            send_nak(NAK_VERSION, fseq, T_HELLO);
            return;
        }
        ready = 1;
        send_ident();
        return;
    }
    if (!ready) {
        send_nak(NAK_NOT_READY, fseq, type);
        return;
    }
    switch (type) {
    case T_COMMAND:
        command_seq = fseq;
        last_command_tick = now_ticks();
        commanded = 1;
        if ((body[0] & F_ESTOP) && !estop)
            estop = 1;
        for (uint8_t j = 0; j < N; j++)
            torque[j] = (int32_t)get_u32(body + 1 + 4 * j);
        enabled = (body[0] & F_ENABLE) && !estop;
        if (enabled)
            watchdog = 0;
        build_commands();
        break;
    case T_RESET:
        if (body[0] & RESET_ESTOP) {
            estop = 0;
            build_commands();
        }
        if (body[0] & RESET_FAULTS) {
            faults = 0;
            memset(bad_replies, 0, sizeof bad_replies);
        }
        break;
    case T_HEARTBEAT:
        break;
    default: /* an MCU -> host type */
        send_nak(NAK_TYPE, fseq, type);
    }
}

/* Bytes from the ring into frames, COBS-decoded in the same pass (one loop over each
 * byte, not a copy and a decode); a frame over PROTO_MAX_PAYLOAD decoded bytes is
 * discarded up to the next delimiter (a resync); a lone delimiter is no frame. */
NAMED static void receive(void)
{
    uint8_t tail = rx_tail, len = frame_len, left = block_left;
    uint8_t flags = rx_flags; /* RX_* below: kept in a register over the loop */
    uint8_t *out = frame + len;
    while (tail != rx_head) {
        uint8_t b = rx_ring[tail];
        tail = (uint8_t)((tail + 1) & (RX_SIZE - 1));
        if (b == 0) {
            rx_tail = tail; /* its room back to the interrupt before the work */
            if ((flags & (RX_STARTED | RX_DISCARDING)) == RX_STARTED)
                on_frame(frame, left ? -1 : (int16_t)(out - frame)); /* cut short: broken */
            out = frame;
            left = flags = 0;
            continue;
        }
        if (flags & RX_DISCARDING)
            continue;
        flags |= RX_STARTED;
        if (left) {
            left--;
        } else { /* a code byte: the block's length, and the zero the last one ended with */
            left = (uint8_t)(b - 1);
            uint8_t due = flags & RX_ZERO_DUE;
            flags = (uint8_t)(b == 0xFF ? flags & ~RX_ZERO_DUE : flags | RX_ZERO_DUE);
            if (!due)
                continue;
            b = 0;
        }
        if (out == frame + PROTO_MAX_PAYLOAD) {
            flags |= RX_DISCARDING;
            continue;
        }
        *out++ = b;
    }
    rx_tail = tail;
    frame_len = (uint8_t)(out - frame);
    block_left = left;
    rx_flags = flags;
}

/* The joints' commands for the next passes. Written only while no pass runs (else at
 * the pass's end): a pass that starts while this writes sends a joint a frame whose
 * CRC-8 fails, and that joint keeps its last command for one more tick. */
static void build_commands(void)
{
    if (spi_busy) {
        commands_changed = 1;
        return;
    }
    commands_changed = 0;
    uint8_t flags = (uint8_t)((enabled ? F_ENABLE : 0) | (estop ? F_ESTOP : 0));
    exchange_seq++;
    for (uint8_t j = 0; j < N; j++) {
        uint8_t *t = spi_tx + j * SPI_FRAME;
        t[0] = flags;
        put_u32(t + 1, (uint32_t)(enabled ? torque[j] : 0));
        t[5] = exchange_seq;
        t[SPI_CMD_CRC] = crc8(t, SPI_CMD_CRC);
    }
    spi_tx_seq = command_seq;
}

/* The tick, after its interrupt: the watchdog. */
NAMED static void on_tick(void)
{
    uint32_t now = now_ticks();
    uint8_t stale = !commanded || now - last_command_tick >= ANAT_TIMEOUT_TICKS;
    if (stale && enabled && !watchdog) {
        watchdog = 1;
        enabled = 0;
        send_fault(FAULT_WATCHDOG, 0xFF, 0);
        build_commands();
    }
}

NAMED static void on_exchanged(void)
{
    for (uint8_t j = 0; j < N; j++) {
        uint8_t *r = spi_rx + j * SPI_FRAME;
        int32_t step = (int32_t)(get_u32(r + 1) - get_u32(readings[j]));
        /* A reply is good when its CRC-8 holds and (once a count is known) the count moved
         * by what a joint can in a tick: a corrupted frame passes a CRC-8 once in 256. */
        uint8_t plausible = !known_counts[j] || (step <= MAX_COUNT_STEP && step >= -MAX_COUNT_STEP);
        if (crc8(r, SPI_STATE_CRC) != r[SPI_STATE_CRC] || !plausible) {
            if (bad_replies[j] < SPI_LINK_LOST && ++bad_replies[j] == SPI_LINK_LOST) {
                faults |= (uint8_t)_BV(j);
                send_fault(FAULT_DRIVER, j, 0);
            }
            continue;
        }
        known_counts[j] = 1;
        bad_replies[j] = 0;
        if ((r[0] & JS_FAULT) && !(faults & _BV(j))) {
            faults |= (uint8_t)_BV(j);
            send_fault(FAULT_ENCODER, j, 0);
        }
        memcpy(readings[j], r + 1, READINGS);
    }
    applied_seq = done_seq;
    if (commands_changed)
        build_commands();
    if (ready)
        send_state();
}

static void setup(void)
{
    /* UART at 1 Mbaud, 8N1: UBRRH, then UBRRL, then UCSRC (URSEL shares UBRRH). */
    UCSRA = _BV(U2X);
    UBRRH = 0;
    UBRRL = H_UBRR;
    UCSRC = _BV(URSEL) | _BV(UCSZ1) | _BV(UCSZ0);
    UCSRB = _BV(RXEN) | _BV(TXEN) | _BV(RXCIE);
    /* SPI master, mode 0, F_CPU / 8; every SS high; SYNC high. */
    DDRA = (uint8_t)((1u << N) - 1);
    PORTA = (uint8_t)((1u << N) - 1);
    DDRB |= _BV(PB4) | _BV(PB5) | _BV(PB7) | _BV(H_SYNC_BIT);
    PORTB |= _BV(PB4) | _BV(H_SYNC_BIT);
    SPCR = _BV(SPE) | _BV(MSTR) | _BV(SPR0);
    SPSR = _BV(SPI2X);
    /* Timer1: CTC (mode 4) at SPI_BYTE_US, the SPI pass's pace; enabled per pass. */
    OCR1A = (uint16_t)(ANAT_F_CPU / 1000000UL * SPI_BYTE_US - 1);
    TCCR1B = _BV(WGM12) | _BV(CS10);
    /* Timer2: CTC at 1 kHz (16 MHz / 64 / 250), the tick. */
    OCR2 = (uint8_t)(ANAT_F_CPU / 64 / (1000000UL / ANAT_PERIOD_US) - 1);
    TCCR2 = _BV(WGM21) | _BV(CS22);
    TIMSK |= _BV(OCIE2);
    build_commands(); /* no ENABLE: the joints hold */
}

int main(void)
{
    setup();
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();
    for (;;) {
        cli();
        uint8_t todo = work;
        if (!todo) {
            sleep_enable();
            sei();
            sleep_cpu(); /* the instruction after sei runs first: no wake-up is lost */
            sleep_disable();
            continue;
        }
        work = 0;
        sei();
        if (todo & W_TICK)
            on_tick();
        receive();
        if (todo & W_PASS)
            on_exchanged();
    }
}
