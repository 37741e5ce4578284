/* anat_simavr: the ANAT's hub and joint ATmega16s under simavr, cycle for cycle.
 *
 * One process runs the hub and N joint MCUs (simavr 1.6) in quanta of --quantum
 * cycles, with
 * - the hub's UART bridged to a raw pty (linked at --link) for the bridge node;
 * - the SPI bus wired by this harness: the hub's SS lines (PA0..) pick the joint, each
 *   byte the hub clocks is exchanged with the joint's SPDR at SCK's byte time; the
 *   hub's SYNC (PB3) drives every joint's INT2 (PB2);
 * - each joint's PWM (OCR1A / ICR1, COM1A1, DIR on PC0) averaged over a physics step
 *   and sent to the plant (the Python plant core and actuator model, on the pipes
 *   --plant-in / --plant-out), which answers with the encoder count and the current
 *   sensor's ADC count at the step's end; the count's edges are replayed on INT0/INT1
 *   as x4 quadrature over the next step, the ADC value on ADC0.
 *
 * --mode lockstep: deterministic. Time runs until the hub has sent a STATE, then
 * waits for the host's next frame (a HEARTBEAT is answered with that STATE again,
 * without time passing, as the emulator does); a frame that brings no STATE within
 * 10 ms (a NAK, anything before the handshake) waits again. However long a live host
 * takes, time waits for it (a process stalled for seconds on a loaded machine changes
 * nothing in the run); a host is gone when it closes the pty (a process that dies
 * closes it): time then runs on, paced to the wall clock, as a robot's does, until a
 * host speaks again. --mode realtime: paced to the wall clock in 100 us chunks, the lag
 * reported; there too a host is gone when it closes the pty.
 *
 * The fixes of the firmware notes (simavr 1.6): the clock and the voltages set by
 * hand; a no-op sleep callback (no wall-clock pacing), bounded by a timer each
 * quantum so that a sleeping core never runs ahead of the others; strict level
 * triggers off; external pin levels for every driven input; the UART's byte time set
 * to 10 bit times; SPI timed by SCK (simavr 1.6 takes 100 us a byte); the ADC's 1023
 * scale (silicon: 1024) compensated.
 *
 * At the end (SIGINT, SIGTERM, or the plant's pipe closing) it prints one line,
 * `anat_simavr: {json}`, with the cycles run, each core's load and the lag; with
 * --profile FILE it writes the hub's awake cycles per instruction address (the cycles
 * each step ran less those it slept: they add up to the load), a line `ADDRESS CYCLES`
 * each (hex byte address, decimal; an interrupt's entry counts to the instruction it
 * interrupted), then `total CYCLES` (firmware_sim.hub_profile reads it).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_eeprom.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_spi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_io.h"

#include "board.h"
#include "proto.h"

#define MAX_JOINTS PROTO_MAX_JOINTS
#define HOST_QUEUE 8192
#define OUT_QUEUE 8192
#define IO_EVERY_CYCLES 1600 /* 100 us: the pty and the wall clock */
#define LOCKSTEP_QUIET_CYCLES (ANAT_F_CPU / 100) /* 10 ms without a STATE: wait again */
#define PROFILE_WORDS 8192 /* the ATmega16's 16 KiB of flash */

typedef struct joint_t {
    avr_t *avr;
    avr_spi_t *spi;
    /* The encoder: the count replayed so far, the plant's, the (A, B) levels. */
    int32_t count, target;
    uint8_t ab;
    avr_cycle_count_t edge_interval;
    uint64_t overruns; /* edges a step could not fit */
    /* The PWM, averaged over the step. */
    double duty_sum;
    uint32_t duty_samples;
    uint8_t spdr_out; /* the byte the joint last wrote to SPDR: its shift register */
} joint_t;

static struct {
    int n;
    avr_t *hub;
    avr_spi_t *hub_spi;
    avr_uart_t *hub_uart;
    joint_t joints[MAX_JOINTS];
    avr_t *cores[MAX_JOINTS + 1];
    uint64_t sleep_cycles[MAX_JOINTS + 1];
    int selected; /* the joint whose SS is low, or -1 */
    uint8_t ss_levels;
    /* Options. */
    int lockstep;
    uint32_t quantum, step_cycles;
    uint16_t count_addr; /* enc_count in a joint's SRAM (for the trace) */
    uint16_t status_addr; /* its drive status (JS_*), 0: none */
    uint64_t host_gone_cycle; /* when a host first closed the pty (0: never) */
    uint64_t injected_at; /* [cycles] the host's last bytes went to the hub */
    int hello_pending; /* a HELLO went in and its answer (IDENT or NAK) has not come out */
    uint64_t boot; /* [cycles] the firmwares' start-up: no host byte reaches them before */
    FILE *trace;
    uint64_t *profile; /* the hub's awake cycles per word address, or NULL */
    int plant_in, plant_out;
    /* The pty. */
    int master;
    char link[512];
    char slave_name[256];
    /* This end of the slave, held while no host is there (without it a read of the
     * master fails, EIO, and poll reports a hang-up); -1 while a host holds it, so that
     * the host closing it is a hang-up on the master: the host is gone. */
    int slave;
    int host_present, host_seen; /* a host holds the pty and has spoken; one ever did */
    /* Host -> hub bytes, fed at the UART's byte time. */
    uint8_t host_q[HOST_QUEUE];
    size_t host_head, host_tail;
    int feeding;
    /* Hub -> host: bytes to write, and the frame being tracked. */
    uint8_t out_q[OUT_QUEUE];
    size_t out_len;
    uint8_t frame[PROTO_MAX_FRAME + 2];
    size_t frame_len;
    uint8_t last_state[PROTO_MAX_FRAME + 2];
    size_t last_state_len;
    int state_sent; /* a STATE went out since the host last spoke */
    /* Figures. */
    uint64_t states, host_frames, steps;
    double lag_sum, lag_max;
    uint64_t lag_samples;
} H;

static volatile sig_atomic_t stop;

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "anat_simavr: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    if (H.link[0])
        unlink(H.link);
    exit(2);
}

static double wall_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int core_index(avr_t *avr)
{
    for (int k = 0; k <= H.n; k++)
        if (H.cores[k] == avr)
            return k;
    return -1;
}

/* Sleep: no wall-clock pacing; count the cycles slept (the core's idle time). */
static void on_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    int k = core_index(avr);
    if (k >= 0)
        H.sleep_cycles[k] += how_long + 1;
}

/* A timer every quantum: a sleeping core wakes at least this often. */
static avr_cycle_count_t quantum_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)param;
    return when + H.quantum;
}

static avr_io_t *find_io(avr_t *avr, const char *kind)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && strcmp(io->kind, kind) == 0)
            return io;
    die("no %s module in the simulated core", kind);
    return NULL;
}

/* A driven input's level: simavr keeps one external mask per port (each ioctl replaces
 * it) and re-asserts it at every PORT write, so the harness keeps every pin it drives. */
static void external_pin(avr_t *avr, char port, int bit, int level)
{
    static struct { avr_t *avr; uint8_t mask[4], value[4]; } ports[MAX_JOINTS + 1];
    int k = core_index(avr);
    if (k < 0)
        die("external_pin on an unknown core");
    int p = port - 'A';
    ports[k].mask[p] |= (uint8_t)(1u << bit);
    if (level)
        ports[k].value[p] |= (uint8_t)(1u << bit);
    else
        ports[k].value[p] &= (uint8_t)~(1u << bit);
    avr_ioport_external_t ext;
    ext.name = (unsigned)port;
    ext.mask = ports[k].mask[p];
    ext.value = ports[k].value[p];
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), level ? 1 : 0);
}

#define PAINT 0xA5 /* the SRAM above the firmware's data, to find the stack's peak */

/* [bytes] the deepest the stack went: from RAMEND down to the first 32 painted bytes. */
static int stack_peak(avr_t *avr)
{
    int run = 0;
    for (int a = (int)avr->ramend; a >= 0x60; a--) {
        if (avr->data[a] != PAINT) {
            run = 0;
        } else if (++run == 32) {
            return (int)avr->ramend - (a + 31);
        }
    }
    return (int)avr->ramend - 0x60 + 1;
}

static avr_t *make_core(const char *elf, const char *what)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0)
        die("cannot read the %s firmware %s", what, elf);
    avr_t *avr = avr_make_mcu_by_name("atmega16");
    if (!avr)
        die("simavr has no atmega16");
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    memset(avr->data + 0x60, PAINT, avr->ramend + 1 - 0x60); /* the start-up code clears
                                                                 .bss and copies .data */
    avr->frequency = ANAT_F_CPU; /* without an .mmcu section simavr runs at 1 MHz */
    avr->vcc = avr->avcc = avr->aref = 5000; /* [mV] (else the ADC assumes 3.3 V) */
    avr->sleep = on_sleep;
    avr->log = LOG_WARNING;
    for (int n = 0; n < 3; n++)
        avr_extint_set_strict_lvl_trig(avr, (uint8_t)n, 0);
    return avr;
}

/* The UART -------------------------------------------------------------------------- */
static void set_byte_time(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)addr;
    (void)v;
    (void)param;
    /* 10 bit times a byte (simavr 1.6 counts 5 data bits and a parity bit): UBRRH is
     * taken as 0, which the hub writes (URSEL shares its address with UCSRC). */
    uint8_t u2x = avr->data[0x2B] & 0x02; /* UCSRA.U2X */
    uint32_t ubrr = avr->data[0x29]; /* UBRRL */
    H.hub_uart->cycles_per_byte = 10u * (u2x ? 8u : 16u) * (ubrr + 1u);
}

static void queue_out(const uint8_t *data, size_t len)
{
    if (H.out_len + len > OUT_QUEUE)
        H.out_len = 0; /* a host that does not read: its bytes are lost, as on a UART */
    memcpy(H.out_q + H.out_len, data, len);
    H.out_len += len;
}

static void flush_out(void)
{
    if (!H.out_len)
        return;
    if (!H.host_present) {
        H.out_len = 0;
        return;
    }
    ssize_t w = write(H.master, H.out_q, H.out_len);
    /* EINTR: a SIGINT or SIGTERM came (no SA_RESTART); the loop ends on it. */
    if (w < 0 && errno != EAGAIN && errno != EIO && errno != EINTR)
        die("write to the pty: %s", strerror(errno));
    H.out_len = 0; /* what the pty had no room for is lost (a receiver overrun) */
}

#define FRAME_COPY (PROTO_MAX_FRAME + 2)

/* A stuffed frame (delimiter included) decoded into payload (FRAME_COPY bytes): its
 * length, or -1 when it is none. */
static int16_t decoded(const uint8_t *frame, size_t len, uint8_t *payload)
{
    if (len < 2 || len > FRAME_COPY)
        return -1;
    memcpy(payload, frame, len);
    return cobs_decode(payload, (uint8_t)(len - 1));
}

static void on_hub_byte(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    queue_out(&b, 1);
    if (H.frame_len < sizeof H.frame)
        H.frame[H.frame_len++] = b;
    if (b != 0)
        return;
    uint8_t copy[FRAME_COPY];
    size_t len = H.frame_len;
    H.frame_len = 0;
    int16_t plen = decoded(H.frame, len, copy);
    if (plen >= 4 && copy[0] == T_IDENT && H.hello_pending)
        H.state_sent = 0; /* lockstep stops at the first STATE after it, as the emulator */
    if (plen >= 4 && (copy[0] == T_IDENT || copy[0] == T_NAK))
        H.hello_pending = 0;
    if (plen >= 4 && copy[0] == T_STATE) {
        memcpy(H.last_state, H.frame, len);
        H.last_state_len = len;
        H.states++;
        H.state_sent = 1;
    }
}

static avr_cycle_count_t feed_host_byte(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (H.host_tail == H.host_head) {
        H.feeding = 0;
        return 0;
    }
    uint8_t b = H.host_q[H.host_tail];
    H.host_tail = (H.host_tail + 1) % HOST_QUEUE;
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), b);
    return when + H.hub_uart->cycles_per_byte;
}

/* Feed the queued host bytes to the hub at the UART's byte time (after its start-up). */
static void kick_feeder(void)
{
    if (!H.feeding && H.host_tail != H.host_head && H.hub->cycle >= H.boot) {
        H.feeding = 1;
        avr_cycle_timer_register(H.hub, H.hub_uart->cycles_per_byte, feed_host_byte, NULL);
    }
}

static void queue_host(const uint8_t *data, size_t len)
{
    H.injected_at = H.hub->cycle;
    for (size_t k = 0; k < len; k++) {
        size_t next = (H.host_head + 1) % HOST_QUEUE;
        if (next == H.host_tail)
            break; /* the host sent more than a UART holds: dropped */
        H.host_q[H.host_head] = data[k];
        H.host_head = next;
    }
    kick_feeder();
}

/* The SPI bus ------------------------------------------------------------------------ */
static avr_cycle_count_t hub_spi_done(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)when;
    (void)param;
    uint8_t out = avr->data[H.hub_spi->r_spdr];
    uint8_t in = 0xFF; /* MISO pulled up: nobody selected */
    if (H.selected >= 0) {
        joint_t *j = &H.joints[H.selected];
        in = j->spdr_out;
        avr_raise_irq(j->spi->io.irq + SPI_IRQ_INPUT, out);
    }
    avr_raise_irq(H.hub_spi->io.irq + SPI_IRQ_INPUT, in);
    return 0;
}

static void hub_spdr_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    static const uint16_t div[4] = {4, 16, 64, 128};
    avr->data[addr] = v;
    avr_regbit_clear(avr, H.hub_spi->spi.raised);
    uint16_t d = div[avr->data[H.hub_spi->r_spcr] & 3];
    if (avr->data[H.hub_spi->r_spsr] & 1) /* SPI2X */
        d >>= 1;
    avr_cycle_timer_register(avr, (avr_cycle_count_t)d * 8u, hub_spi_done, NULL);
}

/* A joint writes SPDR: that byte is what its shift register sends. (simavr 1.6 stores
 * the read buffer into SPDR's memory when the firmware reads SPDR, so after a write and a
 * read its memory holds the received byte, not the one to send.) */
static void joint_spdr_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)avr;
    (void)addr;
    ((joint_t *)param)->spdr_out = v;
}

static void on_ss(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    int bit = (int)(intptr_t)param;
    if (value)
        H.ss_levels |= (uint8_t)(1u << bit);
    else
        H.ss_levels &= (uint8_t)~(1u << bit);
    H.selected = -1;
    int low = 0;
    for (int k = 0; k < H.n; k++)
        if (!(H.ss_levels & (1u << k))) {
            H.selected = k;
            low++;
        }
    if (low > 1)
        H.selected = -1; /* two slaves on MISO: garbage, as on the bus */
}

static void on_sync(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    for (int k = 0; k < H.n; k++)
        external_pin(H.joints[k].avr, 'B', J_SYNC_BIT, value ? 1 : 0);
}

/* The encoders ---------------------------------------------------------------------- */
static const uint8_t FORWARD[4] = {1, 3, 0, 2}; /* (A | B << 1): 0 -> 1 -> 3 -> 2 -> 0 */
static const uint8_t BACKWARD[4] = {2, 0, 3, 1};

static void set_ab(joint_t *j, uint8_t ab)
{
    uint8_t changed = (uint8_t)(ab ^ j->ab);
    j->ab = ab;
    if (changed & 1)
        external_pin(j->avr, 'D', J_ENC_A_BIT, ab & 1);
    if (changed & 2)
        external_pin(j->avr, 'D', J_ENC_B_BIT, (ab >> 1) & 1);
}

static avr_cycle_count_t edge(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    joint_t *j = (joint_t *)param;
    if (j->count == j->target)
        return 0;
    if (j->target > j->count) {
        set_ab(j, FORWARD[j->ab]);
        j->count++;
    } else {
        set_ab(j, BACKWARD[j->ab]);
        j->count--;
    }
    return j->count == j->target ? 0 : when + j->edge_interval;
}

/* Edges from the replayed count to the plant's, spread over 90 % of a step (at least
 * 64 cycles apart, the decoder's ISR; what does not fit is counted as an overrun). */
static void schedule_edges(joint_t *j, int32_t target)
{
    if (j->count != j->target)
        j->overruns += (uint64_t)llabs((long long)j->target - j->count);
    j->target = target;
    uint64_t edges = (uint64_t)llabs((long long)target - j->count);
    if (!edges)
        return;
    avr_cycle_count_t interval = (avr_cycle_count_t)(H.step_cycles * 9 / 10 / edges);
    j->edge_interval = interval < 64 ? 64 : interval;
    avr_cycle_timer_register(j->avr, 1, edge, j);
}

/* The ADC: silicon reads V 1024 / Vref, simavr V 1023 / Vref: the mV it turns back
 * into the silicon's count. */
static void set_adc(joint_t *j, uint16_t count)
{
    if (count > 1023)
        count = 1023;
    uint32_t mv = (uint32_t)((count * 5000u + 1022u) / 1023u);
    avr_raise_irq(avr_io_getirq(j->avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0), mv);
}

/* The PWM's signed duty now, from the timer registers and the DIR pin. */
static double duty_now(joint_t *j)
{
    uint8_t *d = j->avr->data;
    if (!(d[0x4F] & 0x80)) /* TCCR1A.COM1A1 off: the pin is PORTD5, low */
        return 0.0;
    double ocr = (double)(d[0x4A] | (d[0x4B] << 8)); /* OCR1AL, OCR1AH */
    double top = (double)(d[0x46] | (d[0x47] << 8)); /* ICR1L, ICR1H */
    double duty = (ocr + 1.0) / (top + 1.0);
    if (duty > 1.0)
        duty = 1.0;
    return (d[0x35] & (1u << J_DIR_BIT)) ? -duty : duty; /* PORTC */
}

/* The plant --------------------------------------------------------------------------- */
static void read_all(int fd, void *buf, size_t len)
{
    uint8_t *p = buf;
    while (len) {
        ssize_t r = read(fd, p, len);
        if (r == 0) {
            stop = 1;
            memset(p, 0, len);
            return;
        }
        if (r < 0) {
            if (errno == EINTR)
                continue;
            die("read from the plant: %s", strerror(errno));
        }
        p += r;
        len -= (size_t)r;
    }
}

static void write_all(int fd, const void *buf, size_t len)
{
    const uint8_t *p = buf;
    while (len) {
        ssize_t w = write(fd, p, len);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            if (errno == EPIPE) {
                stop = 1;
                return;
            }
            die("write to the plant: %s", strerror(errno));
        }
        p += w;
        len -= (size_t)w;
    }
}

/* The plant's answer: per joint the count (i32) and the ADC count (u16). */
static void read_answer(int32_t *count, uint16_t *adc)
{
    uint8_t buf[MAX_JOINTS * 6];
    read_all(H.plant_in, buf, (size_t)H.n * 6);
    for (int k = 0; k < H.n; k++) {
        count[k] = (int32_t)get_u32(buf + 6 * k);
        adc[k] = get_u16(buf + 6 * k + 4);
    }
}

static void physics_step(uint64_t cycle)
{
    uint8_t req[8 + MAX_JOINTS * 8];
    double duty[MAX_JOINTS];
    memcpy(req, &cycle, 8);
    for (int k = 0; k < H.n; k++) {
        joint_t *j = &H.joints[k];
        duty[k] = j->duty_samples ? j->duty_sum / j->duty_samples : 0.0;
        memcpy(req + 8 + 8 * k, &duty[k], 8);
        j->duty_sum = 0.0;
        j->duty_samples = 0;
    }
    write_all(H.plant_out, req, 8 + (size_t)H.n * 8);
    int32_t count[MAX_JOINTS];
    uint16_t adc[MAX_JOINTS];
    read_answer(count, adc);
    if (stop)
        return;
    if (H.trace) {
        fprintf(H.trace, "%llu", (unsigned long long)cycle);
        for (int k = 0; k < H.n; k++) {
            joint_t *j = &H.joints[k];
            uint8_t *d = j->avr->data;
            int32_t fw = (int32_t)get_u32(d + H.count_addr);
            /* the firmware's count, the count replayed, the plant's new one, the duty
             * averaged, OCR1A, DIR, COM1A1, the drive's status */
            fprintf(H.trace, ",%d,%d,%d,%.6f,%u,%u,%u,%u", fw, j->count, count[k], duty[k],
                    (unsigned)(d[0x4A] | (d[0x4B] << 8)), (unsigned)((d[0x35] >> J_DIR_BIT) & 1),
                    (unsigned)((d[0x4F] >> 7) & 1), H.status_addr ? d[H.status_addr] : 0u);
        }
        fputc('\n', H.trace);
    }
    for (int k = 0; k < H.n; k++) {
        schedule_edges(&H.joints[k], count[k]);
        set_adc(&H.joints[k], adc[k]);
    }
    H.steps++;
}

/* The pty --------------------------------------------------------------------------- */
static void open_pty(const char *link)
{
    int slave;
    char *name = H.slave_name;
    if (openpty(&H.master, &slave, name, NULL, NULL) != 0)
        die("openpty: %s", strerror(errno));
    struct termios t;
    tcgetattr(slave, &t);
    cfmakeraw(&t);
    tcsetattr(slave, TCSANOW, &t);
    H.slave = slave;
    fcntl(H.master, F_SETFL, fcntl(H.master, F_GETFL) | O_NONBLOCK);
    if (link) {
        snprintf(H.link, sizeof H.link, "%s", link);
        unlink(link);
        if (symlink(name, link) != 0)
            die("symlink %s: %s", link, strerror(errno));
    }
    printf("anat_simavr: %s, %d joints, on %s\n", H.lockstep ? "lockstep" : "realtime", H.n,
           name);
    fflush(stdout);
}

/* The type of a stuffed frame (delimiter included), or 0 when it is not one. */
static uint8_t frame_type(const uint8_t *frame, size_t len)
{
    uint8_t payload[FRAME_COPY];
    return decoded(frame, len, payload) >= 4 ? payload[0] : 0;
}

static int is_heartbeat(const uint8_t *frame, size_t len)
{
    uint8_t payload[FRAME_COPY];
    return decoded(frame, len, payload) == 4 && payload[0] == T_HEARTBEAT
           && crc16(payload, 2) == get_u16(payload + 2);
}

/* The host's bytes, whole frames to the hub (a run too long for a frame passes as it
 * comes); while waiting (lockstep) a HEARTBEAT is answered with the last STATE and a
 * lone delimiter (the bridge's keep-alive) is taken as a sign of life: neither goes
 * further. Returns whether another frame came. */
static int host_bytes(const uint8_t *data, size_t len, int waiting)
{
    static uint8_t frame[PROTO_MAX_FRAME + 2];
    static size_t flen;
    static int passing;
    int spoke = 0;
    for (size_t k = 0; k < len; k++) {
        uint8_t b = data[k];
        if (passing) {
            queue_host(&b, 1);
            if (b == 0) {
                passing = 0;
                spoke = 1;
                H.host_frames++;
            }
            continue;
        }
        frame[flen++] = b;
        if (b != 0) {
            if (flen == sizeof frame) {
                queue_host(frame, flen);
                flen = 0;
                passing = 1;
            }
            continue;
        }
        if (waiting && flen == 1) {
            flen = 0; /* a keep-alive */
            continue;
        }
        H.host_frames++;
        int heartbeat = is_heartbeat(frame, flen);
        if (frame_type(frame, flen) == T_HELLO)
            H.hello_pending = 1; /* lockstep waits for its IDENT too */
        if (waiting && heartbeat && H.last_state_len) {
            queue_out(H.last_state, H.last_state_len);
        } else {
            queue_host(frame, flen);
            spoke |= !heartbeat;
        }
        flen = 0;
    }
    return spoke;
}

/* The host closed the pty (its last descriptor of the slave): it is gone. This end
 * takes the slave again, which ends the hang-up, until the next host speaks. */
static void host_hung_up(void)
{
    if (H.host_present && !H.host_gone_cycle)
        H.host_gone_cycle = H.hub->cycle;
    H.host_present = 0;
    if (H.slave < 0 && (H.slave = open(H.slave_name, O_RDWR | O_NOCTTY)) < 0)
        die("reopen %s: %s", H.slave_name, strerror(errno));
}

/* Read what the host sent, waiting up to timeout_us for it. */
static int service_pty(long timeout_us, int waiting)
{
    struct pollfd p = {.fd = H.master, .events = POLLIN};
    struct timespec ts = {.tv_sec = timeout_us / 1000000, .tv_nsec = (timeout_us % 1000000) * 1000};
    int r = ppoll(&p, 1, &ts, NULL);
    if (r < 0) {
        if (errno == EINTR)
            return 0;
        die("poll: %s", strerror(errno));
    }
    int spoke = 0;
    if (p.revents & POLLIN) {
        uint8_t buf[4096];
        ssize_t got = read(H.master, buf, sizeof buf);
        if (got > 0) {
            H.host_present = H.host_seen = 1;
            if (H.slave >= 0) { /* the host holds the slave now: its close is a hang-up */
                close(H.slave);
                H.slave = -1;
            }
            spoke = host_bytes(buf, (size_t)got, waiting);
        } else if (got < 0 && errno == EIO) {
            host_hung_up();
        }
    } else if (p.revents & POLLHUP) {
        host_hung_up();
    }
    return spoke;
}

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

static void usage(void)
{
    fprintf(stderr,
            "usage: anat_simavr --hub ELF --joint ELF --joints N --plant-in FD --plant-out FD\n"
            "                   [--link PATH] [--mode lockstep|realtime] [--step-us US]\n"
            "                   [--quantum CYCLES] [--count-addr ADDR] [--trace FILE]\n"
            "                   [--status-addr ADDR] [--profile FILE]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *hub_elf = NULL, *joint_elf = NULL, *link = NULL, *trace = NULL;
    const char *profile = NULL;
    uint32_t step_us = 250;
    H.n = 0;
    H.quantum = 16;
    H.lockstep = 1;
    H.plant_in = H.plant_out = -1;
    H.selected = -1;
    H.ss_levels = 0xFF;
    static struct option opts[] = {
        {"hub", 1, 0, 'h'}, {"joint", 1, 0, 'j'}, {"joints", 1, 0, 'n'},
        {"link", 1, 0, 'l'}, {"mode", 1, 0, 'm'}, {"step-us", 1, 0, 's'},
        {"quantum", 1, 0, 'q'}, {"plant-in", 1, 0, 'i'}, {"plant-out", 1, 0, 'o'},
        {"count-addr", 1, 0, 'c'}, {"trace", 1, 0, 't'}, {"status-addr", 1, 0, 'S'},
        {"profile", 1, 0, 'P'}, {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'h': hub_elf = optarg; break;
        case 'j': joint_elf = optarg; break;
        case 'n': H.n = atoi(optarg); break;
        case 'l': link = optarg; break;
        case 'm':
            if (strcmp(optarg, "lockstep") && strcmp(optarg, "realtime"))
                usage();
            H.lockstep = strcmp(optarg, "lockstep") == 0;
            break;
        case 's': step_us = (uint32_t)atoi(optarg); break;
        case 'q': H.quantum = (uint32_t)atoi(optarg); break;
        case 'i': H.plant_in = atoi(optarg); break;
        case 'o': H.plant_out = atoi(optarg); break;
        case 'c': H.count_addr = (uint16_t)strtoul(optarg, NULL, 0); break;
        case 'S': H.status_addr = (uint16_t)strtoul(optarg, NULL, 0); break;
        case 't': trace = optarg; break;
        case 'P': profile = optarg; break;
        default: usage();
        }
    }
    if (!hub_elf || !joint_elf || H.n < 1 || H.n > MAX_JOINTS || H.plant_in < 0
        || H.plant_out < 0 || step_us < 10 || H.quantum < 1)
        usage();
    H.step_cycles = (uint32_t)(ANAT_F_CPU / 1000000UL * step_us);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: poll returns on SIGTERM */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (trace && !(H.trace = fopen(trace, "w")))
        die("cannot write %s", trace);
    FILE *profile_file = NULL;
    if (profile) {
        if (!(profile_file = fopen(profile, "w")))
            die("cannot write %s", profile);
        if (!(H.profile = calloc(PROFILE_WORDS, sizeof *H.profile)))
            die("no memory for the profile");
    }

    /* The hub. */
    H.hub = make_core(hub_elf, "hub");
    H.cores[0] = H.hub;
    H.hub_uart = (avr_uart_t *)find_io(H.hub, "uart");
    H.hub_spi = (avr_spi_t *)find_io(H.hub, "spi");
    uint32_t flags = 0;
    avr_ioctl(H.hub, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(H.hub, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(H.hub, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_hub_byte, NULL);
    avr_register_io_write(H.hub, 0x29, set_byte_time, NULL); /* UBRRL */
    avr_register_io_write(H.hub, 0x2B, set_byte_time, NULL); /* UCSRA */
    H.hub_uart->cycles_per_byte = 160; /* 1 Mbaud until the firmware sets it */
    /* The SPI master's SPDR: this harness clocks the bytes. */
    avr_io_addr_t spdr = AVR_DATA_TO_IO(H.hub_spi->r_spdr);
    H.hub->io[spdr].w.c = hub_spdr_write;
    H.hub->io[spdr].w.param = NULL;
    for (int k = 0; k < H.n; k++)
        avr_irq_register_notify(avr_io_getirq(H.hub, AVR_IOCTL_IOPORT_GETIRQ('A'), k), on_ss,
                                (void *)(intptr_t)k);
    avr_irq_register_notify(avr_io_getirq(H.hub, AVR_IOCTL_IOPORT_GETIRQ('B'), H_SYNC_BIT),
                            on_sync, NULL);

    /* The plant's start: each joint's count (the EEPROM's home word) and ADC. */
    int32_t count[MAX_JOINTS];
    uint16_t adc[MAX_JOINTS];
    read_answer(count, adc);
    if (stop)
        die("the plant closed its pipe before the start");
    for (int k = 0; k < H.n; k++) {
        joint_t *j = &H.joints[k];
        j->avr = make_core(joint_elf, "joint");
        H.cores[k + 1] = j->avr;
        j->spi = (avr_spi_t *)find_io(j->avr, "spi");
        avr_register_io_write(j->avr, j->spi->r_spdr, joint_spdr_write, j);
        for (int b = 0; b < 3; b++)
            external_pin(j->avr, 'C', J_SLOT_SHIFT + b, (k >> b) & 1);
        external_pin(j->avr, 'D', J_ENC_A_BIT, 0);
        external_pin(j->avr, 'D', J_ENC_B_BIT, 0);
        external_pin(j->avr, 'B', J_SYNC_BIT, 1);
        uint8_t home[4];
        put_u32(home, (uint32_t)count[k]);
        avr_eeprom_desc_t ee = {.ee = home, .offset = 0, .size = 4};
        avr_ioctl(j->avr, AVR_IOCTL_EEPROM_SET, &ee);
        j->count = j->target = count[k];
        set_adc(j, adc[k]);
    }
    for (int k = 0; k <= H.n; k++)
        avr_cycle_timer_register(H.cores[k], H.quantum, quantum_tick, NULL);
    open_pty(link);

    uint64_t now = 0, next_step = H.step_cycles, next_io = IO_EVERY_CYCLES;
    double t0 = wall_now(), paced_from = 0.0;
    uint64_t paced_cycle = 0;
    int waiting = 0; /* lockstep: for the host's next frame */
    uint64_t boot = H.boot = ANAT_F_CPU / 200; /* 5 ms for the firmwares' setup first */
    while (!stop) {
        if (waiting) {
            flush_out();
            int spoke = service_pty(200000, 1);
            flush_out();
            if (spoke) {
                waiting = 0;
                H.state_sent = 0;
            } else if (H.host_seen && !H.host_present) {
                waiting = 0; /* the host is gone: time runs on at the wall clock's pace */
                paced_from = wall_now();
                paced_cycle = now;
            }
            continue;
        }
        uint64_t target = now + H.quantum;
        for (int k = 0; k <= H.n; k++) {
            avr_t *avr = H.cores[k];
            while (avr->cycle < target) {
                avr_flashaddr_t pc = avr->pc;
                avr_cycle_count_t was = avr->cycle;
                uint64_t slept = H.sleep_cycles[k];
                int st = avr_run(avr);
                if (k == 0 && H.profile && pc / 2 < PROFILE_WORDS) /* awake, as the load */
                    H.profile[pc / 2] += (avr->cycle - was) - (H.sleep_cycles[k] - slept);
                if (st == cpu_Done || st == cpu_Crashed)
                    die("core %d stopped (state %d) at cycle %llu", k, st,
                        (unsigned long long)avr->cycle);
            }
        }
        now = target;
        for (int k = 0; k < H.n; k++) {
            H.joints[k].duty_sum += duty_now(&H.joints[k]);
            H.joints[k].duty_samples++;
        }
        kick_feeder();
        if (now >= next_step) {
            physics_step(now);
            next_step += H.step_cycles;
        }
        /* Lockstep: before the first host, after the firmwares' start; then after each
         * STATE, or LOCKSTEP_QUIET after the host's last bytes went in when none came (a
         * NAK, an answer before the handshake). Never with a frame half sent: the hub's
         * UART idle (UCSRB.UDRIE off: its transmit ring is empty), no frame begun; nor
         * before a HELLO's IDENT (a streaming hub may send a STATE before it). */
        if (H.lockstep) {
            int idle = H.frame_len == 0 && !(H.hub->data[0x2A] & (1u << 5))
                       && (!H.hello_pending || now - H.injected_at >= LOCKSTEP_QUIET_CYCLES);
            if (!H.host_seen ? now >= boot
                             : H.host_present && idle
                                   && (H.state_sent || now - H.injected_at >= LOCKSTEP_QUIET_CYCLES)) {
                waiting = 1;
                continue;
            }
        }
        if (now >= next_io) {
            next_io += IO_EVERY_CYCLES;
            int free_running = H.lockstep && !H.host_present;
            if (!H.lockstep || free_running) {
                double base = H.lockstep ? paced_from : t0;
                uint64_t from = H.lockstep ? paced_cycle : 0;
                double due = base + (double)(now - from) / ANAT_F_CPU;
                double lag = wall_now() - due;
                if (!H.lockstep) {
                    H.lag_sum += lag > 0 ? lag : 0;
                    H.lag_max = lag > H.lag_max ? lag : H.lag_max;
                    H.lag_samples++;
                }
                long wait_us = lag < 0 ? (long)(-lag * 1e6) : 0;
                flush_out();
                if (service_pty(wait_us, 0) && free_running) {
                    H.state_sent = 0; /* a host again: lockstep from its next STATE */
                }
                flush_out();
            } else if (!H.state_sent) {
                /* Lockstep: what the hub sent goes out as it comes, but from a STATE on it
                 * is held until the wait begins (the UART idle after the frames that
                 * follow it); and what the host sends is read only while waiting (a
                 * HEARTBEAT polling meanwhile would otherwise reach the hub at whatever
                 * cycle this process read it). So the host's bytes always come in at the
                 * same moments: the same run gives the same bytes. */
                flush_out();
            }
        }
    }
    flush_out();
    double wall = wall_now() - t0;
    printf("anat_simavr: {\"cycles\": %llu, \"seconds\": %.6f, \"wall_s\": %.3f, \"steps\": %llu, "
           "\"states\": %llu, \"host_frames\": %llu, \"lag_mean_s\": %.6f, \"lag_max_s\": %.6f, "
           "\"load\": [",
           (unsigned long long)now, (double)now / ANAT_F_CPU, wall,
           (unsigned long long)H.steps, (unsigned long long)H.states,
           (unsigned long long)H.host_frames,
           H.lag_samples ? H.lag_sum / (double)H.lag_samples : 0.0, H.lag_max);
    for (int k = 0; k <= H.n; k++)
        printf("%s%.4f", k ? ", " : "",
               now ? 1.0 - (double)H.sleep_cycles[k] / (double)H.cores[k]->cycle : 0.0);
    printf("], \"stack_bytes\": [");
    for (int k = 0; k <= H.n; k++)
        printf("%s%d", k ? ", " : "", stack_peak(H.cores[k]));
    printf("], \"host_gone_s\": %.6f", (double)H.host_gone_cycle / ANAT_F_CPU);
    printf(", \"encoder_overruns\": [");
    for (int k = 0; k < H.n; k++)
        printf("%s%llu", k ? ", " : "", (unsigned long long)H.joints[k].overruns);
    printf("]");
    printf("}\n");
    fflush(stdout);
    if (profile_file) {
        for (uint32_t w = 0; w < PROFILE_WORDS; w++)
            if (H.profile[w])
                fprintf(profile_file, "%x %llu\n", w * 2, (unsigned long long)H.profile[w]);
        fprintf(profile_file, "total %llu\n", (unsigned long long)H.hub->cycle);
        fclose(profile_file);
    }
    if (H.trace)
        fclose(H.trace);
    if (H.link[0])
        unlink(H.link);
    if (H.slave >= 0)
        close(H.slave);
    close(H.master);
    return 0;
}
