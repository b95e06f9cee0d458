/* USART0 with interrupt-driven ring buffers: see uart.h. */
#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "config.h"

#if defined(USART_RX_vect)
#define APF_UART_RX_vect USART_RX_vect
#define APF_UART_UDRE_vect USART_UDRE_vect
#else
#define APF_UART_RX_vect USART0_RX_vect
#define APF_UART_UDRE_vect USART0_UDRE_vect
#endif

#define RX_MASK (UART_RX_SIZE - 1u)
#define TX_MASK (UART_TX_SIZE - 1u)

static uint8_t rx_buf[UART_RX_SIZE];
static volatile uint8_t rx_head; /* written by the ISR */
static volatile uint8_t rx_tail; /* written by the main loop */
static volatile uint16_t rx_overruns;

static uint8_t tx_buf[UART_TX_SIZE];
static volatile uint8_t tx_head; /* written by the main loop */
static volatile uint8_t tx_tail; /* written by the ISR */

void uart_init(void)
{
    /* Double speed: 16 MHz / (8 * (3 + 1)) = 500000 bit/s exactly (115200 would be 117647,
     * +2.1 %). The rounding formula serves any UART_BAUD. */
    const uint16_t ubrr = (uint16_t)((F_CPU + 4UL * UART_BAUD) / (8UL * UART_BAUD) - 1UL);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0A = (uint8_t)(1u << U2X0);
    UCSR0C = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00)); /* 8N1 */
    UCSR0B = (uint8_t)((1u << RXEN0) | (1u << TXEN0) | (1u << RXCIE0));
}

ISR(APF_UART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) & RX_MASK);
    if (next == rx_tail) {
        rx_overruns++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

ISR(APF_UART_UDRE_vect)
{
    uint8_t t = tx_tail;
    if (t == tx_head) {
        UCSR0B &= (uint8_t) ~(1u << UDRIE0); /* ring empty */
        return;
    }
    UDR0 = tx_buf[t];
    tx_tail = (uint8_t)((t + 1u) & TX_MASK);
}

bool uart_read(uint8_t *b)
{
    uint8_t t = rx_tail;
    if (t == rx_head) {
        return false;
    }
    *b = rx_buf[t];
    rx_tail = (uint8_t)((t + 1u) & RX_MASK);
    return true;
}

void uart_write(const uint8_t *data, uint8_t len)
{
    for (uint8_t i = 0; i < len; i++) {
        uint8_t next = (uint8_t)((tx_head + 1u) & TX_MASK);
        while (next == tx_tail) {
            /* full: the UDRE interrupt drains it (interrupts are on in the main loop) */
        }
        tx_buf[tx_head] = data[i];
        tx_head = next;
        UCSR0B |= (uint8_t)(1u << UDRIE0);
    }
}

uint16_t uart_rx_overruns(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_overruns; }
    return n;
}
