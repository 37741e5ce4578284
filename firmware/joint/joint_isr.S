/* The joint's SPI interrupt, in assembly: the hub clocks the next byte SPI_BYTE_US after
 * the last (4 us of it on the wire), so SPDR must be reloaded within about 96 cycles even
 * when an encoder interrupt was running; in C the prologue alone took 20. Here the next
 * byte (spi_next, prepared by the previous interrupt) goes out 12 cycles after entry,
 * then the received byte is stored and the following one prepared.
 * State shared with joint.c: spi_tx, spi_rx, spi_index, spi_next, spi_done. */
#include <avr/io.h>
#include "board.h"

#define IO(reg) _SFR_IO_ADDR(reg)

    .section .text
    .global SPI_STC_vect
SPI_STC_vect:
    push r24
    lds  r24, spi_next
    out  IO(SPDR), r24           /* first: the hub's next byte may come soon */
    in   r24, IO(SREG)
    push r24
    push r25
    push r30
    push r31
    in   r25, IO(SPDR)           /* the byte received (the read buffer) */
    lds  r30, spi_index
    cpi  r30, SPI_FRAME
    brsh 9f                      /* past the frame: fill, ignored */
    ldi  r31, 0
    subi r30, lo8(-(spi_rx))
    sbci r31, hi8(-(spi_rx))
    st   Z, r25
    lds  r30, spi_index
    inc  r30
    sts  spi_index, r30
    ldi  r24, 0
    cpi  r30, SPI_FRAME - 1
    brsh 1f
    ldi  r31, 0                  /* the byte after the one just loaded */
    subi r30, lo8(-(spi_tx + 1))
    sbci r31, hi8(-(spi_tx + 1))
    ld   r24, Z
1:  sts  spi_next, r24
    lds  r30, spi_index
    cpi  r30, SPI_FRAME
    brne 9f
    ldi  r24, 1                  /* the frame is in */
    sts  spi_done, r24
9:  pop  r31
    pop  r30
    pop  r25
    pop  r24
    out  IO(SREG), r24
    pop  r24
    reti
