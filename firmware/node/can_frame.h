/*
 * can_frame.h - one classic CAN frame as the node and its HAL exchange it.
 */
#ifndef COVCTL_NODE_CAN_FRAME_H
#define COVCTL_NODE_CAN_FRAME_H

#include <stdint.h>

#define CAN_STD_ID_MAX 0x7FFU
#define CAN_EXT_ID_MAX 0x1FFFFFFFU

typedef struct {
    uint32_t id;      /* 11-bit (ext = 0) or 29-bit (ext = 1) identifier */
    uint8_t ext;      /* 1: extended frame */
    uint8_t dlc;      /* 0..8 data bytes */
    uint8_t data[8];  /* bytes from dlc on are 0 */
} can_frame_t;

#endif /* COVCTL_NODE_CAN_FRAME_H */
