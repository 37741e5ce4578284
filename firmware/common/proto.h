/* The ANAT microcontroller link, PROTOCOL.md version 1: constants, CRCs, COBS.
 *
 * Shared by the hub firmware (the UART to the PC), the joint firmware (the SPI
 * exchange's CRC-8) and the simavr harness (which reads the hub's frames), so that
 * the bytes are the ones anat_hw_bridge/protocol.py encodes.
 */
#ifndef ANAT_PROTO_H
#define ANAT_PROTO_H

#include <stdint.h>

#define PROTO_VERSION 1
#define PROTO_MAX_PAYLOAD 96 /* type .. CRC */
#define PROTO_MAX_FRAME (PROTO_MAX_PAYLOAD + 2) /* COBS byte + delimiter */
#define PROTO_MAX_JOINTS 7

/* Message types: host -> MCU below 0x80, MCU -> host from 0x80. */
#define T_HELLO 0x01
#define T_COMMAND 0x10
#define T_HEARTBEAT 0x12
#define T_RESET 0x13
#define T_IDENT 0x81
#define T_STATE 0x90
#define T_FAULT 0x91
#define T_NAK 0x92

/* COMMAND flags, STATE status bits, RESET bits. */
#define F_ENABLE 0x01
#define F_ESTOP 0x02
#define ST_ENABLED 0x01
#define ST_ESTOP 0x02
#define ST_WATCHDOG 0x04
#define ST_FAULT 0x08
#define RESET_ESTOP 0x01
#define RESET_FAULTS 0x02

/* NAK reasons and FAULT codes. */
#define NAK_CRC 1
#define NAK_LENGTH 2
#define NAK_TYPE 3
#define NAK_VERSION 4
#define NAK_NOT_READY 5
#define FAULT_OVERCURRENT 1
#define FAULT_ENCODER 2
#define FAULT_DRIVER 3
#define FAULT_WATCHDOG 4

/* Body sizes [bytes] for n joints; -1: unknown type. */
int16_t proto_body_size(uint8_t type, uint8_t n);

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), table-driven: check value 0x29B1. */
uint16_t crc16(const uint8_t *data, uint8_t len);
/* CRC-8/SMBUS (poly 0x07, init 0x00), table-driven: the SPI exchange's check. */
uint8_t crc8(const uint8_t *data, uint8_t len);

/* COBS-encode len bytes (len <= 254) into out, delimiter included; returns the length. */
uint8_t cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out);
/* COBS-decode len bytes (no delimiter) in place; returns the payload length, or -1. */
int16_t cobs_decode(uint8_t *buf, uint8_t len);

/* Little endian fields. */
static inline void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static inline uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

#endif
