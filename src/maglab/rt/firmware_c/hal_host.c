/* hal_host.c: the firmware as a POSIX program (tests, rehearsal). The serial line is a file descriptor (a
 * pseudo-terminal's master end, --serial-fd N) or a terminal device (--serial PATH, set raw); the "board" is
 * maglab's twin: the emulator process (maglab emulate, or maglab.rt.emulator.serve) over UDP on 127.0.0.1,
 * spoken to with the emulator's own frames (maglab.rt.protocol). A twin sample's arrival is the sampling tick;
 * the actuator write is a command frame answering it. --trace PATH writes one line per event (microseconds on
 * CLOCK_MONOTONIC):  T t_us seq sensor current_A true_gap_m driver_output contact status   (a twin sample)
 *                    A t_us command_V                                                     (an actuator write)
 *                    H t_us kind seq                                                      (a valid host frame)
 * --clock-ppm X makes the firmware's clock (hal_micros) run X ppm fast (negative: slow), as a board's crystal;
 * the twin's sample clock is the emulator's (maglab emulate --twin-clock-ppm).
 *
 * usage: maglab_fw_host (--serial-fd N | --serial PATH) (--udp-fd N | --udp-port P) --twin-port P [--trace PATH]
 *        [--clock-ppm X]
 */
#define _DEFAULT_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "maglab_frame.h"
#include "maglab_fw.h"
#include "maglab_hal.h"

#define TWIN_KIND_SAMPLE 1
#define TWIN_KIND_COMMAND 2
#define TWIN_SAMPLE_BYTES 42   /* <qddddbB */
#define TWIN_COMMAND_BYTES 12  /* <Id */

static int serial_fd = -1, twin_fd = -1;
static struct sockaddr_in twin_address;
static FILE *trace;
static uint8_t rx[512];
static size_t rx_length, rx_position;
static mf_decoder host_frames;   /* a second decoder over the received bytes, for the trace only */
static double clock_rate = 1.0;  /* the firmware's microseconds per true microsecond (--clock-ppm) */

static int have_sample, tick_pending;
static uint32_t twin_seq, command_seq;
static int64_t twin_stamp_ns;
static double twin_sensor = NAN, twin_current_A = NAN;

static uint64_t now_us64(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

uint32_t hal_micros(void)
{
    return (uint32_t)(uint64_t)((double)now_us64() * clock_rate);
}

static uint64_t get_u64(const uint8_t *p)
{
    uint64_t value = 0;
    int i;
    for (i = 7; i >= 0; --i) {
        value = (value << 8) | p[i];
    }
    return value;
}

static double get_f64(const uint8_t *p)
{
    uint64_t bits = get_u64(p);
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static void put_f64(uint8_t *p, double value)
{
    uint64_t bits;
    int i;
    memcpy(&bits, &value, sizeof bits);
    for (i = 0; i < 8; ++i) {
        p[i] = (uint8_t)(bits >> (8 * i));
    }
}

static void receive_twin(void)
{
    uint8_t datagram[256];
    mf_frame f;
    for (;;) {
        ssize_t n = recv(twin_fd, datagram, sizeof datagram, 0);
        int64_t stamp;
        if (n <= 0) {
            return;
        }
        if (datagram[n - 1] == 0) {
            --n;
        }
        if (!mf_decode(datagram, (uint16_t)n, &f) || f.kind != TWIN_KIND_SAMPLE || f.length != TWIN_SAMPLE_BYTES) {
            continue;
        }
        stamp = (int64_t)get_u64(f.payload);
        /* a newer sample, or the frozen plant's sample 0 again at a newer instant */
        if (have_sample && ((int32_t)(f.seq - twin_seq) < 0 || (f.seq == twin_seq && stamp <= twin_stamp_ns))) {
            continue;
        }
        have_sample = 1;
        tick_pending = 1;
        twin_seq = f.seq;
        twin_stamp_ns = stamp;
        twin_sensor = get_f64(f.payload + 8);
        twin_current_A = get_f64(f.payload + 16);
        if (trace) {
            fprintf(trace, "T %llu %lu %.17g %.17g %.17g %.17g %d %u\n", (unsigned long long)now_us64(),
                    (unsigned long)f.seq, twin_sensor, twin_current_A, get_f64(f.payload + 24),
                    get_f64(f.payload + 32), (int)(int8_t)f.payload[40], (unsigned)f.payload[41]);
        }
    }
}

int hal_tick(void)
{
    receive_twin();
    if (!tick_pending) {
        return 0;
    }
    tick_pending = 0;
    return 1;
}

double hal_adc_read(void)
{
    return twin_sensor;
}

double hal_current_read(void)
{
    return twin_current_A;
}

void hal_actuator_write(double command_V)
{
    uint8_t payload[TWIN_COMMAND_BYTES];
    uint8_t wire[MF_MAX_WIRE];
    uint16_t n;
    mf_put_u32(payload, twin_seq);
    put_f64(payload + 4, command_V);
    n = mf_encode(TWIN_KIND_COMMAND, command_seq++, payload, TWIN_COMMAND_BYTES, wire);
    sendto(twin_fd, wire, n, 0, (const struct sockaddr *)&twin_address, sizeof twin_address);
    if (trace) {
        fprintf(trace, "A %llu %.17g\n", (unsigned long long)now_us64(), command_V);
    }
}

int hal_serial_read(void)
{
    if (rx_position >= rx_length) {
        ssize_t n = read(serial_fd, rx, sizeof rx);   /* EAGAIN, or EIO while no slave is open: nothing */
        size_t i;
        if (n <= 0) {
            return -1;
        }
        rx_length = (size_t)n;
        rx_position = 0;
        for (i = 0; trace && i < rx_length; ++i) {
            mf_frame f;
            if (mf_decoder_push(&host_frames, rx[i], &f)) {
                fprintf(trace, "H %llu %u %lu\n", (unsigned long long)now_us64(), (unsigned)f.kind,
                        (unsigned long)f.seq);
            }
        }
    }
    return rx[rx_position++];
}

void hal_serial_write(const uint8_t *data, uint16_t length)
{
    /* non-blocking: with nobody reading, a full line drops the frame (as a UART with no listener would) */
    if (write(serial_fd, data, length) < 0 && errno != EAGAIN && errno != EIO) {
        perror("maglab_fw_host: serial write");
    }
}

void hal_idle(uint32_t max_us)
{
    fd_set readable;
    struct timeval timeout;
    FD_ZERO(&readable);
    FD_SET(serial_fd, &readable);
    FD_SET(twin_fd, &readable);
    timeout.tv_sec = (time_t)(max_us / 1000000u);
    timeout.tv_usec = (suseconds_t)(max_us % 1000000u);
    select((serial_fd > twin_fd ? serial_fd : twin_fd) + 1, &readable, NULL, NULL, &timeout);
}

static void usage(const char *why)
{
    fprintf(stderr, "maglab_fw_host: %s\nusage: maglab_fw_host (--serial-fd N | --serial PATH) "
                    "(--udp-fd N | --udp-port P) --twin-port P [--trace PATH] [--clock-ppm X]\n", why);
    exit(2);
}

static int open_serial(const char *path)
{
    struct termios tio;
    int fd = open(path, O_RDWR | O_NOCTTY);
    if (fd < 0 || tcgetattr(fd, &tio) != 0) {
        perror(path);
        exit(2);
    }
    cfmakeraw(&tio);
    tcsetattr(fd, TCSANOW, &tio);
    return fd;
}

static int bind_udp(long port)
{
    struct sockaddr_in local;
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    memset(&local, 0, sizeof local);
    local.sin_family = AF_INET;
    local.sin_port = htons((uint16_t)port);
    local.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || bind(fd, (const struct sockaddr *)&local, sizeof local) != 0) {
        perror("maglab_fw_host: UDP bind");
        exit(2);
    }
    return fd;
}

static long number(const char *option, const char *text, long low, long high)
{
    char *end;
    long value = strtol(text, &end, 10);
    if (*text == '\0' || *end != '\0' || value < low || value > high) {
        fprintf(stderr, "maglab_fw_host: the '%s' option must be an integer in [%ld, %ld]. Got '%s' instead.\n",
                option, low, high, text);
        exit(2);
    }
    return value;
}

int main(int argc, char **argv)
{
    long twin_port = -1;
    pid_t parent = getppid();
    int i;
    for (i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--serial-fd") == 0) {
            serial_fd = (int)number(argv[i], argv[i + 1], 0, 65535);
        } else if (strcmp(argv[i], "--serial") == 0) {
            serial_fd = open_serial(argv[i + 1]);
        } else if (strcmp(argv[i], "--udp-fd") == 0) {
            twin_fd = (int)number(argv[i], argv[i + 1], 0, 65535);
        } else if (strcmp(argv[i], "--udp-port") == 0) {
            twin_fd = bind_udp(number(argv[i], argv[i + 1], 1, 65535));
        } else if (strcmp(argv[i], "--twin-port") == 0) {
            twin_port = number(argv[i], argv[i + 1], 1, 65535);
        } else if (strcmp(argv[i], "--clock-ppm") == 0) {
            clock_rate = 1.0 + 1e-6 * (double)number(argv[i], argv[i + 1], -20000, 20000);
        } else if (strcmp(argv[i], "--trace") == 0) {
            trace = fopen(argv[i + 1], "w");
            if (!trace) {
                perror(argv[i + 1]);
                exit(2);
            }
            setvbuf(trace, NULL, _IOLBF, 0);
        } else {
            usage("unknown option");
        }
    }
    if (i != argc || serial_fd < 0 || twin_fd < 0 || twin_port < 0) {
        usage("give a serial line, a UDP socket and the twin's port");
    }
    fcntl(serial_fd, F_SETFL, fcntl(serial_fd, F_GETFL) | O_NONBLOCK);
    fcntl(twin_fd, F_SETFL, fcntl(twin_fd, F_GETFL) | O_NONBLOCK);
    memset(&twin_address, 0, sizeof twin_address);
    twin_address.sin_family = AF_INET;
    twin_address.sin_port = htons((uint16_t)twin_port);
    twin_address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    mf_decoder_init(&host_frames);
    maglab_fw_init();
    while (getppid() == parent) {   /* ends with its parent (or a signal) */
        maglab_fw_poll();
        hal_idle(1000);
    }
    return 0;
}
