/* hal_avr.c: the firmware on an ATmega328P at F_CPU (16 MHz on an Arduino Uno or Nano).
 *   sampling tick: Timer1 in CTC mode at FW_PERIOD_US (prescaler 64, 4 us resolution); hal_micros from it;
 *   sensor: ADC0 (10 bits, AVcc reference), a front end mapping [FW_ADC_MIN, FW_ADC_MAX] onto 0-5 V;
 *   actuator: Timer2 fast PWM on OC2A (PB3, Arduino pin 11) at F_CPU/256, a filter and the amplifier mapping
 *   duty 0-100 % onto [FW_DAC_MIN_V, FW_DAC_MAX_V];
 *   serial: USART0 at FW_BAUD (8N1, double speed), received bytes queued by the RX interrupt.
 * Build: avr-gcc -mmcu=atmega328p -DF_CPU=16000000UL -Os (see the generated Makefile; avr-libc has no HUGE_VAL,
 * the Makefile defines it as the compiler's infinity). avr-gcc's double is 32 bits: the controller runs in float.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <math.h>
#include <util/atomic.h>

#include "maglab_fw.h"
#include "maglab_fw_config.h"
#include "maglab_hal.h"

#define TIMER1_COUNTS (FW_PERIOD_US * (F_CPU / 1000000UL) / 64UL)   /* per sampling period */
#define TIMER1_US_PER_COUNT (64UL / (F_CPU / 1000000UL))
#define RX_QUEUE 64u

#if TIMER1_COUNTS > 65536UL || TIMER1_COUNTS < 2UL
#error "the sampling period does not fit Timer1 with prescaler 64"
#endif

static volatile uint32_t periods;
static volatile uint8_t tick_flag;
static volatile uint8_t rx_queue[RX_QUEUE];
static volatile uint8_t rx_head, rx_tail;
static double sensor_value;

ISR(TIMER1_COMPA_vect)
{
    ++periods;
    tick_flag = 1;
}

ISR(USART_RX_vect)
{
    uint8_t byte = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) % RX_QUEUE);
    if (next != rx_tail) {   /* a full queue drops the byte: its frame fails its CRC */
        rx_queue[rx_head] = byte;
        rx_head = next;
    }
}

uint32_t hal_micros(void)
{
    uint32_t n;
    uint16_t count;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        n = periods;
        count = TCNT1;
        if (TIFR1 & _BV(OCF1A)) {   /* a compare match not yet serviced */
            ++n;
            count = TCNT1;
        }
    }
    return n * (uint32_t)FW_PERIOD_US + (uint32_t)count * TIMER1_US_PER_COUNT;
}

int hal_tick(void)
{
    uint16_t code;
    uint8_t pending;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        pending = tick_flag;
        tick_flag = 0;
    }
    if (!pending) {
        return 0;
    }
    ADCSRA |= _BV(ADSC);
    while (ADCSRA & _BV(ADSC)) {
    }
    code = ADC;
    sensor_value = FW_ADC_MIN + (FW_ADC_MAX - FW_ADC_MIN) * (double)code / 1023.0;
    return 1;
}

double hal_adc_read(void)
{
    return sensor_value;
}

double hal_current_read(void)
{
    return NAN;
}

void hal_actuator_write(double command_V)
{
    double duty = (command_V - FW_DAC_MIN_V) / (FW_DAC_MAX_V - FW_DAC_MIN_V);
    if (!(duty > 0.0)) {
        duty = 0.0;
    } else if (duty > 1.0) {
        duty = 1.0;
    }
    OCR2A = (uint8_t)(duty * 255.0 + 0.5);
}

int hal_serial_read(void)
{
    int byte = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (rx_tail != rx_head) {
            byte = rx_queue[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1u) % RX_QUEUE);
        }
    }
    return byte;
}

void hal_serial_write(const uint8_t *data, uint16_t length)
{
    uint16_t i;
    for (i = 0; i < length; ++i) {
        while (!(UCSR0A & _BV(UDRE0))) {
        }
        UDR0 = data[i];
    }
}

void hal_idle(uint32_t max_us)
{
    (void)max_us;   /* the main loop polls; an interrupt wakes nothing that is asleep */
}

int main(void)
{
    /* USART0: 8N1, double speed */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(F_CPU / (8.0 * FW_BAUD) - 0.5);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    /* ADC0, AVcc reference, clock F_CPU/128 */
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    /* Timer2 fast PWM on OC2A, the coil-off duty first */
    DDRB |= _BV(DDB3);
    TCCR2A = _BV(COM2A1) | _BV(WGM21) | _BV(WGM20);
    TCCR2B = _BV(CS20);
    hal_actuator_write(FW_SAFE_COMMAND_V);
    /* Timer1 CTC: the sampling tick */
    OCR1A = (uint16_t)(TIMER1_COUNTS - 1UL);
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
    TIMSK1 = _BV(OCIE1A);
    maglab_fw_init();
    sei();
    for (;;) {
        maglab_fw_poll();
        hal_idle(0);
    }
}
