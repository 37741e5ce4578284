/* The link's CRCs on the AVR (proto.h declares them; proto.c has the tables and, for
 * the host, the same loops in C).
 *
 * Each table sits on a 256-byte page of flash, so an entry's address is its page and
 * the index, with no addition: CRC-16 takes 15 cycles a byte (avr-gcc made 22 of the C
 * loop), CRC-8 9 (13). The hub runs them over 150 bytes a millisecond.
 *
 *   uint16_t crc16(const uint8_t *data, uint8_t len)   data in r25:r24, len in r22
 *   uint8_t crc8(const uint8_t *data, uint8_t len)
 * They use r22, r24-r27, r30 and r31, call-clobbered in avr-gcc's ABI; r1 stays 0. */

    .section .text.crc16, "ax", @progbits
    .global crc16
crc16:
    movw r26, r24                /* X: the data */
    ldi  r24, 0xFF               /* the register, r25:r24, starts at 0xFFFF */
    ldi  r25, 0xFF
    tst  r22
    breq 2f
1:  ld   r30, X+
    eor  r30, r25                /* the index: the register's high byte ^ the data */
    ldi  r31, hi8(crc16_hi)
    lpm  r25, Z                  /* high = crc16_hi[index] ^ low */
    eor  r25, r24
    ldi  r31, hi8(crc16_lo)
    lpm  r24, Z                  /* low = crc16_lo[index] */
    dec  r22
    brne 1b
2:  ret

    .section .text.crc8, "ax", @progbits
    .global crc8
crc8:
    movw r26, r24
    ldi  r24, 0
    tst  r22
    breq 2f
    ldi  r31, hi8(crc8_table)
1:  ld   r30, X+
    eor  r30, r24
    lpm  r24, Z
    dec  r22
    brne 1b
2:  ret
