/* USART0, 8N1, interrupt-driven RX and TX ring buffers. */
#ifndef APF_UART_H
#define APF_UART_H

#include <stdbool.h>
#include <stdint.h>

#define UART_RX_SIZE 128u /* [bytes], power of two */
#define UART_TX_SIZE 128u /* [bytes], power of two, > the largest frame (46 bytes) */

void uart_init(void);
/* Next received byte into *b; false when none is waiting. */
bool uart_read(uint8_t *b);
/* Queue len bytes for sending; waits (interrupts on) while the TX ring is full. */
void uart_write(const uint8_t *data, uint8_t len);
/* Bytes lost because the RX ring was full. */
uint16_t uart_rx_overruns(void);

#endif /* APF_UART_H */
