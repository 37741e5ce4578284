/* The ANAT drive boards: pin map, clock, timers and the SPI exchange (firmware/README.md).
 *
 * One ATmega16 per joint and one hub, all at 16 MHz. The simavr harness wires the
 * same pins, so this header is the one place both agree on.
 */
#ifndef ANAT_BOARD_H
#define ANAT_BOARD_H

#define ANAT_F_CPU 16000000UL

/* Joint MCU ------------------------------------------------------------------------
 * PD5/OC1A PWM to the H-bridge (Timer1 mode 14, TOP = ANAT_PWM_LEVELS - 1: 20 kHz);
 * PC0 direction (1: negative torque); PD2/INT0 encoder A, PD3/INT1 encoder B (x4,
 * any edge); PA0/ADC0 the current sensor (2.5 V at 0 A, +/- the driver's limit over
 * 0..5 V); PB2/INT2 SYNC from the hub (falling edge: sample); PB4..PB7 SPI slave
 * (SS, MOSI, MISO, SCK); PC5..PC7 the board's slot strap, the joint index (PC5 LSB). */
#define J_DIR_BIT 0 /* PORTC */
#define J_PWM_BIT 5 /* PORTD, OC1A */
#define J_ENC_A_BIT 2 /* PORTD, INT0 */
#define J_ENC_B_BIT 3 /* PORTD, INT1 */
#define J_SYNC_BIT 2 /* PORTB, INT2 */
#define J_SLOT_SHIFT 5 /* PINC >> 5 */

/* Hub MCU --------------------------------------------------------------------------
 * PD0/PD1 the UART to the PC (1 Mbaud, 8N1, U2X, UBRR = 1); PB4..PB7 SPI master;
 * PA0..PA6 the joints' SS lines (active low, joint i on PAi); PB3 SYNC to every joint's
 * INT2 (a low pulse at each tick). */
#define H_SYNC_BIT 3 /* PORTB */
#define H_UBRR 1 /* with U2X: 16 MHz / (8 (1 + 1)) = 1 Mbaud, 0 % error */

/* The SPI exchange, once per tick and joint ---------------------------------------
 * SPI mode 0, MSB first, SCK = F_CPU / 8 (2 MHz, 4 us a byte); the hub clocks one byte
 * every SPI_BYTE_US (the slave reloads SPDR in between, an encoder interrupt perhaps
 * running first) after waiting SPI_SYNC_US for
 * the joints to latch their readings on SYNC. SPI_FRAME bytes each way, at once:
 *   hub -> joint: flags (F_ENABLE, F_ESTOP), torque i32 [torque LSB], exchange seq,
 *                 CRC-8 of bytes 0..5, then 0 fill;
 *   joint -> hub: status (JS_*), count i32, velocity i16 [ANAT_VELOCITY_LSB],
 *                 current i16 [ANAT_CURRENT_LSB], CRC-8 of bytes 0..8;
 * the readings are the ones latched at this tick's SYNC; the command acts at once. */
#define SPI_FRAME 10
#define SPI_CMD_CRC 6
#define SPI_STATE_CRC 9
#define SPI_BYTE_US 12
#define SPI_SYNC_US 36
#define JS_ENABLED 0x01 /* the host's torque is applied */
#define JS_HOLDING 0x02 /* the command-loss reaction acts */
#define JS_WATCHDOG 0x04 /* no valid exchange within the timeout */
#define JS_FAULT 0x08 /* an encoder fault (an impossible quadrature step) */

#endif
