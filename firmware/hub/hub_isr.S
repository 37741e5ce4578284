/* The hub's three interrupts that run at the byte rate (about 130 a millisecond), in
 * assembly: in C each cost about 100 cycles (the prologue saves every call-clobbered
 * register), which with the protocol's work left the main loop no time at 1 kHz.
 *
 * TIMER1_COMPA: one SPI byte of the pass every SPI_BYTE_US (the joint reloads its SPDR
 *               in between), and the UART polled, in and out (1 Mbaud is a byte every
 *               10 us: each poll drains the USART's 2-byte receive FIFO, and sends one
 *               byte, 10 of every 12 us of the line);
 *               at the pass's end the main loop is told (W_PASS) and the UART's own
 *               interrupts come back. Three interrupts at 100 kHz each took the CPU.
 * USART_UDRE:   one byte of the transmit ring; the interrupt is off when it is empty.
 * USART_RXC:    one byte into the receive ring; a delimiter (or a half-full ring)
 *               wakes the main loop (W_FRAME).
 * The state they share with hub.c is declared there (extern "C" names, volatile).
 * None relies on r1 being zero: an interrupt can fall between a MUL and its clr r1. */
#include <avr/io.h>
#include "board.h"
#include "drive_table.h"
#include "hub_shared.h"

#define IO(reg) _SFR_IO_ADDR(reg)
/* The replies' offset from the commands in spi_tx (hub.c), within an LDD's reach. */
#define SPI_RX_OFFSET (ANAT_JOINTS * SPI_FRAME)
#if SPI_RX_OFFSET > 63
#error "spi_rx is beyond an LDD displacement from spi_tx: more joints need another layout"
#endif

/* One received byte (in r25) into the ring; W_FRAME on a delimiter or a half-full ring.
 * Uses r24, r30, r31. */
.macro RX_PUSH
    lds  r30, rx_head
    mov  r24, r30
    inc  r24
    andi r24, RX_SIZE - 1
    lds  r31, rx_tail
    cp   r24, r31
    brne 1f
    lds  r24, rx_overflows       /* full: the byte is lost, counted */
    subi r24, 0xFF
    sts  rx_overflows, r24
    lds  r24, rx_overflows + 1
    sbci r24, 0xFF
    sts  rx_overflows + 1, r24
    rjmp 3f
1:  ldi  r31, 0
    subi r30, lo8(-(rx_ring))
    sbci r31, hi8(-(rx_ring))
    st   Z, r25
    sts  rx_head, r24
    tst  r25                     /* a delimiter: a frame for the main loop */
    breq 2f
    lds  r31, rx_tail            /* or the ring half full */
    sub  r24, r31
    andi r24, RX_SIZE - 1
    cpi  r24, RX_SIZE / 2
    brne 3f
2:  lds  r24, work
    ori  r24, W_FRAME
    sts  work, r24
3:
.endm

/* One byte of the transmit ring into UDR, if there is one. Uses r24, r30, r31. */
.macro TX_SEND
    lds  r30, tx_tail
    lds  r24, tx_head
    cp   r30, r24
    breq 1f
    ldi  r31, 0
    subi r30, lo8(-(tx_ring))
    sbci r31, hi8(-(tx_ring))
    ld   r24, Z
    out  IO(UDR), r24
    lds  r24, tx_tail            /* a 256-byte ring: the index wraps by itself */
    inc  r24
    sts  tx_tail, r24
1:
.endm

    .section .text

    .global TIMER1_COMPA_vect
TIMER1_COMPA_vect:
    push r24
    in   r24, IO(SREG)
    push r24
    push r25
    push r30
    push r31
t1_uart:
0:  sbis IO(UCSRA), RXC          /* the UART in and out, polled: their interrupts are */
    rjmp 4f                      /* off during the pass (one interrupt, not three); */
    in   r25, IO(UDR)            /* every byte the receive FIFO holds */
    RX_PUSH
    rjmp 0b
4:  sbis IO(UCSRA), UDRE
    rjmp 5f
    TX_SEND
5:
t1_spi:                          /* the pass (a label of its own: a profile names it) */
    lds  r24, spi_wait
    tst  r24
    breq 1f
    dec  r24                     /* the joints latch their readings after SYNC */
    sts  spi_wait, r24
    breq 0f
    rjmp 9f
0:  sts  spi_k, r24              /* r24 = 0: joint 0, byte 0 */
    ldi  r24, SPI_FRAME
    sts  spi_left, r24
    ldi  r24, 1
    sts  spi_ss, r24
    cbi  IO(PORTA), 0
    lds  r24, spi_tx
    out  IO(SPDR), r24
    rjmp 9f
1:  lds  r24, spi_k              /* a byte is in: store it (spi_rx follows spi_tx) */
    mov  r30, r24
    ldi  r31, 0
    subi r30, lo8(-(spi_tx))
    sbci r31, hi8(-(spi_tx))     /* Z: spi_tx + k */
    in   r25, IO(SPDR)
    std  Z + SPI_RX_OFFSET, r25  /* spi_rx[k] */
    inc  r24
    sts  spi_k, r24
    lds  r25, spi_left
    dec  r25
    sts  spi_left, r25
    breq 2f
    ldd  r24, Z + 1              /* the next byte of this joint */
    out  IO(SPDR), r24
    rjmp 9f
2:  lds  r25, spi_ss             /* this joint is done: deselect it */
    in   r24, IO(PORTA)
    or   r24, r25
    out  IO(PORTA), r24
    lds  r24, spi_k
    cpi  r24, ANAT_JOINTS * SPI_FRAME
    brsh 3f
    lsl  r25                     /* select the next joint, send its first byte */
    sts  spi_ss, r25
    com  r25
    in   r24, IO(PORTA)
    and  r24, r25
    out  IO(PORTA), r24
    ldi  r24, SPI_FRAME
    sts  spi_left, r24
    ldd  r24, Z + 1
    out  IO(SPDR), r24
    rjmp 9f
3:  in   r24, IO(TIMSK)          /* the pass is over */
    andi r24, ~(1 << OCIE1A)
    out  IO(TIMSK), r24
    sbi  IO(UCSRB), RXCIE        /* the UART's interrupts again */
    lds  r30, tx_tail
    lds  r24, tx_head
    cp   r30, r24
    breq 6f
    sbi  IO(UCSRB), UDRIE
6:
    lds  r24, pass_tick
    sts  done_tick, r24
    lds  r24, pass_tick + 1
    sts  done_tick + 1, r24
    lds  r24, pass_tick + 2
    sts  done_tick + 2, r24
    lds  r24, pass_tick + 3
    sts  done_tick + 3, r24
    lds  r24, pass_seq
    sts  done_seq, r24
    ldi  r24, 0
    sts  spi_busy, r24
    lds  r24, work
    ori  r24, W_PASS
    sts  work, r24
9:  pop  r31
    pop  r30
    pop  r25
    pop  r24
    out  IO(SREG), r24
    pop  r24
    reti

    .global USART_UDRE_vect
USART_UDRE_vect:
    push r24
    in   r24, IO(SREG)
    push r24
    push r30
    push r31
    lds  r30, tx_tail
    lds  r24, tx_head
    cp   r30, r24
    brne 1f
    cbi  IO(UCSRB), UDRIE        /* empty: off until the next frame */
    rjmp 9f
1:  TX_SEND
9:  pop  r31
    pop  r30
    pop  r24
    out  IO(SREG), r24
    pop  r24
    reti

    .global USART_RXC_vect
USART_RXC_vect:
    push r24
    in   r24, IO(SREG)
    push r24
    push r25
    push r30
    push r31
    in   r25, IO(UDR)
    RX_PUSH
    pop  r31
    pop  r30
    pop  r25
    pop  r24
    out  IO(SREG), r24
    pop  r24
    reti
