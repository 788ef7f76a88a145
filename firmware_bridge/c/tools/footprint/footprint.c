/* footprint.c: the smallest board around the library, for the Cortex-M4 footprint only
 * (`make arm`): the port's functions are stubs a real board replaces with its UART, SysTick,
 * flash driver and motion control. Typical configuration: the MM_CFG_* defaults (stream 64
 * commands, RX ring 512 bytes, program 4096 bytes in two flash slots, TX queue 512 bytes). */
#include "mm_mcu.h"

static mm_mcu mcu;
static mm_retained retained __attribute__((section(".noinit")));
static volatile uint32_t systick_ms;
static volatile uint8_t uart_dr;

static uint32_t tick(void *ctx) { (void)ctx; return systick_ms; }

static size_t uart_write(void *ctx, const uint8_t *data, size_t n)
{
    (void)ctx;
    if (n) {
        uart_dr = data[0];                    /* a TX register taking one byte per call */
        return 1;
    }
    return 0;
}

static int flash_erase(void *ctx, uint8_t slot) { (void)ctx; (void)slot; return 0; }

static int flash_write(void *ctx, uint8_t slot, uint32_t offset, const uint8_t *data, size_t n)
{
    (void)ctx; (void)slot; (void)offset; (void)data; (void)n;
    return 0;
}

static int flash_read(void *ctx, uint8_t slot, uint32_t offset, uint8_t *data, size_t n)
{
    (void)ctx; (void)slot; (void)offset;
    while (n--) {
        *data++ = 0xFFu;
    }
    return 0;
}

static void motion(void *ctx, const uint8_t *c, uint8_t len, uint8_t source, uint32_t index, mm_motion *out)
{
    (void)ctx; (void)len; (void)source;
    out->ms = c[0];
    out->x = (uint8_t)index;                  /* stands for the board's odometry and sensors */
    out->walls = c[0];
}

static const mm_port port = {0, tick, uart_write, flash_erase, flash_write, flash_read, motion, 0};

void USART1_IRQHandler(void);
void SysTick_Handler(void);

void USART1_IRQHandler(void) { mm_rx_isr(&mcu, uart_dr); }
void SysTick_Handler(void) { systick_ms++; }

int main(void)
{
    mm_init(&mcu, &port, &retained, 0);
    for (;;) {
        mm_poll(&mcu);
    }
}
