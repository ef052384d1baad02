/* maglab_fw.c: the microcontroller side of maglab's serial backend (docs/real-time.md "Serial protocol").
 *
 * Each sampling instant: read the sensor, then in "controller" mode run the difference equations
 * (maglab_controller.c) on e = r - z (z from the sensor's calibration), clamp and write the command; send a
 * sample frame to the host. In "io" mode the host's command frames are written to the actuator on arrival.
 * The first host frame chooses the mode (command: io, reference: controller) and starts the run. No valid host
 * frame for FW_TIMEOUT_US, a safe frame from the host, or a non-finite command latches the safe state: the
 * coil-off command, rewritten every period, until the microcontroller is reset.
 */
#include <stdint.h>

#include "maglab_controller.h"
#include "maglab_frame.h"
#include "maglab_fw.h"
#include "maglab_fw_config.h"
#include "maglab_hal.h"

enum { FW_IDLE, FW_RUNNING, FW_SAFE };

static maglab_controller_state controller;
static mf_decoder decoder;
static uint8_t state, mode, latched_bits, host_seen;
static uint32_t seq, host_seq, last_host_us;
static double reference_m, command_V;
static uint16_t stale_commands;

static double gap_m(double y)
{
    /* inverse of the piecewise-linear calibration, the end zones extrapolated (maglab.sim.sensors) */
    const int increasing = fw_slopes[0] > 0.0;
    int k = 0;
    while (k < FW_CURVE_BREAKPOINTS) {
        double yb = fw_slopes[k] * fw_breakpoints_m[k] + fw_intercepts[k];
        if ((increasing && y < yb) || (!increasing && y > yb)) {
            break;
        }
        ++k;
    }
    return (y - fw_intercepts[k]) / fw_slopes[k];
}

static void latch_safe(uint8_t bits)
{
    state = FW_SAFE;
    latched_bits |= bits;
    command_V = FW_SAFE_COMMAND_V;
    hal_actuator_write(command_V);
}

/* Clamp to the driver's input range; 1 if it had to. A non-finite command latches the safe state. */
static int apply_command(double u)
{
    int clipped = 0;
    if (u != u) {
        latch_safe(FW_STATUS_HOST_SAFE);
        return 0;
    }
    if (u < FW_COMMAND_MIN_V) {
        u = FW_COMMAND_MIN_V;
        clipped = 1;
    } else if (u > FW_COMMAND_MAX_V) {
        u = FW_COMMAND_MAX_V;
        clipped = 1;
    }
    command_V = u;
    hal_actuator_write(u);
    return clipped;
}

static void handle(const mf_frame *f)
{
    uint32_t answered;
    if (f->kind != FW_KIND_COMMAND && f->kind != FW_KIND_REFERENCE && f->kind != FW_KIND_SAFE) {
        decoder.rejected++;
        return;
    }
    if (host_seen && (int32_t)(f->seq - host_seq) <= 0) {   /* old or repeated: not a sign of life */
        decoder.rejected++;
        return;
    }
    if (f->kind == FW_KIND_SAFE) {
        host_seen = 1;
        host_seq = f->seq;
        last_host_us = hal_micros();
        latch_safe(FW_STATUS_HOST_SAFE);
        return;
    }
    if (f->length != FW_HOST_PAYLOAD_BYTES || (mode != 0 && f->kind != mode)) {
        decoder.rejected++;
        return;
    }
    host_seen = 1;
    host_seq = f->seq;
    last_host_us = hal_micros();   /* the arrival: a poll loop reads the line at once */
    if (state == FW_SAFE) {
        return;
    }
    if (state == FW_IDLE) {
        state = FW_RUNNING;
        mode = f->kind;
        maglab_controller_reset(&controller);
    }
    answered = mf_get_u32(f->payload);
    if (f->kind == FW_KIND_REFERENCE) {
        reference_m = mf_get_f32(f->payload + 4);
    } else if ((uint32_t)(seq - 1u - answered) <= FW_MAX_COMMAND_AGE) {
        apply_command(mf_get_f32(f->payload + 4));
    } else {
        stale_commands++;
    }
}

static void send_sample(uint32_t stamp_us, double sensor, double current_A, uint8_t status)
{
    uint8_t payload[FW_SAMPLE_PAYLOAD_BYTES];
    uint8_t wire[MF_MAX_WIRE];
    mf_put_u32(payload, stamp_us);
    mf_put_f32(payload + 4, sensor);
    mf_put_f32(payload + 8, current_A);
    mf_put_f32(payload + 12, command_V);
    payload[16] = status;
    mf_put_u16(payload + 17, FW_SIGNATURE);
    mf_put_u16(payload + 19, (uint16_t)(decoder.rejected + stale_commands));
    mf_put_u32(payload + 21, host_seq);       /* the last host frame accepted, and when (the host's clock offset) */
    mf_put_u32(payload + 25, last_host_us);
    hal_serial_write(wire, mf_encode(FW_KIND_SAMPLE, seq, payload, FW_SAMPLE_PAYLOAD_BYTES, wire));
    ++seq;
}

static void tick(uint32_t now_us)
{
    double sensor = hal_adc_read();
    double current_A = hal_current_read();
    uint8_t status = 0;
    if (sensor <= FW_ADC_MIN || sensor >= FW_ADC_MAX) {
        status |= FW_STATUS_ADC_CLIPPED;
    }
    if (state == FW_RUNNING && mode == FW_KIND_REFERENCE) {
        double u = FW_U0_V + maglab_controller_step(&controller, reference_m - gap_m(sensor));
        if (apply_command(u)) {
            status |= FW_STATUS_DAC_CLIPPED;
        }
    } else if (state == FW_SAFE) {
        hal_actuator_write(FW_SAFE_COMMAND_V);
    }
    status |= latched_bits;
    if (state == FW_RUNNING) {
        status |= FW_STATUS_RUNNING;
    }
    if (mode == FW_KIND_REFERENCE) {
        status |= FW_STATUS_CONTROLLER;
    }
    send_sample(now_us, sensor, current_A, status);
}

void maglab_fw_init(void)
{
    maglab_controller_init(&controller);
    mf_decoder_init(&decoder);
    state = FW_IDLE;
    mode = 0;
    latched_bits = 0;
    host_seen = 0;
    seq = 0;
    host_seq = 0;
    last_host_us = 0;
    reference_m = 0.0;
    command_V = FW_SAFE_COMMAND_V;
    stale_commands = 0;
}

void maglab_fw_poll(void)
{
    mf_frame frame;
    int byte;
    uint32_t now_us;
    while ((byte = hal_serial_read()) >= 0) {
        if (mf_decoder_push(&decoder, (uint8_t)byte, &frame)) {
            handle(&frame);
        }
    }
    now_us = hal_micros();
    if (state == FW_RUNNING && (uint32_t)(now_us - last_host_us) > FW_TIMEOUT_US) {
        latch_safe(FW_STATUS_HOST_SILENT);
    }
    if (hal_tick()) {
        tick(now_us);
    }
}
