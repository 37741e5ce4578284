/* What hub.c and its interrupts in hub_isr.S share: sizes and the main loop's flags. */
#ifndef ANAT_HUB_SHARED_H
#define ANAT_HUB_SHARED_H

#define RX_SIZE 128 /* the receive ring (PROTOCOL.md: the host keeps one frame in flight) */
#define TX_SIZE 256 /* a STATE, an IDENT and NAKs; a uint8_t index wraps by itself */

/* What the main loop has to do (set by the interrupts; one byte, so that waking for an
 * interrupt that needs nothing of it costs a load and a branch). */
#define W_TICK 0x01
#define W_FRAME 0x02 /* a delimiter came: a frame to decode */
#define W_PASS 0x04 /* the SPI pass is over */

#endif
