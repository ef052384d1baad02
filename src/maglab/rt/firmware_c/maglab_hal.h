/* maglab_hal.h: what the firmware needs from a board (maglab, docs/real-time.md "Serial protocol").
 * Each HAL (hal_host.c: a POSIX program on a pseudo-terminal and the twin over UDP; hal_avr.c: an ATmega328P)
 * implements these functions and owns main(), which calls maglab_fw_init() once, then maglab_fw_poll() and
 * hal_idle() forever.
 */
#ifndef MAGLAB_HAL_H
#define MAGLAB_HAL_H

#include <stdint.h>

/* Free-running time in microseconds; wraps at 2^32 (the firmware only takes differences). */
uint32_t hal_micros(void);

/* 1 once per sampling instant (a timer on a board; a twin sample's arrival on the host), else 0. */
int hal_tick(void);

/* The sensor value taken at the last sampling instant, in the calibration's unit (V, or m). */
double hal_adc_read(void);

/* The coil current at the last sampling instant (A); NAN when the board does not measure it. */
double hal_current_read(void);

/* Set the driver input (V); held until the next call (a DAC or a filtered PWM). */
void hal_actuator_write(double command_V);

/* The next byte received from the host (0-255), or -1 when none is waiting. */
int hal_serial_read(void);

/* Send bytes to the host (a board blocks until they are queued; the host HAL drops them if the line is full). */
void hal_serial_write(const uint8_t *data, uint16_t length);

/* Wait at most max_us for something to do (a byte, a tick); may return at once. */
void hal_idle(uint32_t max_us);

#endif /* MAGLAB_HAL_H */
