/*
 * apf_simavr: run the base firmware in simavr with USART0 bridged to a pseudo-terminal, in
 * (approximately) real time, and record what the step/dir/enable pins and the step interrupt
 * do, in simulated CPU cycles.
 *
 *   apf_simavr [-b uno|mega2560] [-f HZ] [-l LINK] [-s STATS.json] [-r] FIRMWARE.elf
 *     -b  board: pin map and MCU (default uno: ATmega328P + CNC Shield V3)
 *     -f  CPU clock [Hz] (default 16000000)
 *     -l  also make LINK a symlink to the pty (e.g. /tmp/apf_mcu)
 *     -s  write statistics as JSON to this file every 50 ms of simulated time and at exit
 *     -r  run as fast as possible instead of in real time
 *
 * Prints "PTY /dev/pts/N" on stdout once the port is ready. SIGTERM/SIGINT end it (the stats
 * file is written last); SIGUSR1 writes the stats file at once; SIGUSR2 restarts the step-period
 * (rising edge to rising edge) minimum/maximum.
 *
 * The pty bridge is this program's own, single-threaded one rather than simavr's uart_pty part,
 * which (Debian's simavr 1.6) feeds the UART from its own thread without a lock. Bytes from the
 * host are fed to the UART at the wire rate (10 bit times per 8N1 byte), honouring the UART's
 * XOFF when its FIFO is full.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_irq.h"
#include "sim_time.h"

#include "../config.h" /* UART_BAUD: the firmware's line speed */

#define NMOTORS 4
#define BAUD ((unsigned)UART_BAUD)

struct pin {
    char port;
    int bit;
};

struct board {
    const char *name;
    const char *mcu;
    int step_vector; /* TIMER1_COMPA_vect_num */
    struct pin step[NMOTORS], dir[NMOTORS], en;
};

static const struct board boards[] = {
    {"uno", "atmega328p", 11,
     {{'D', 2}, {'D', 3}, {'D', 4}, {'B', 4}},
     {{'D', 5}, {'D', 6}, {'D', 7}, {'B', 5}},
     {'B', 0}},
    {"mega2560", "atmega2560", 17,
     {{'E', 4}, {'E', 5}, {'G', 5}, {'B', 6}},
     {{'E', 3}, {'H', 3}, {'H', 4}, {'B', 7}},
     {'H', 5}},
};

struct motor_stats {
    int level, dir;
    uint64_t rising;
    int64_t position; /* +1 per rising edge with DIR low, -1 with DIR high */
    avr_cycle_count_t last_rise, last_fall, last_dir_change;
    int64_t min_high, min_low, min_dir_setup; /* [cycles], -1 = not seen */
    avr_cycle_count_t first_edge, last_edge;
    int64_t min_period, max_period; /* rising to rising [cycles] since the last SIGUSR2 */
    uint64_t periods;
};

static avr_t *avr;
static struct motor_stats mot[NMOTORS];
static int en_level = -1;
static uint64_t en_changes;
static avr_cycle_count_t isr_enter;
static int isr_in;
static uint64_t isr_count, isr_cycles;
static int64_t isr_max;
static uint64_t sleep_cycles;

static uint8_t rxq[8192];
static size_t rxq_head, rxq_tail; /* host -> AVR */
static uint8_t txq[65536];
static size_t txq_len; /* AVR -> host */
static uint64_t rx_bytes, rx_dropped, tx_bytes, tx_dropped;
static avr_cycle_count_t last_rx_cycle;
static int uart_xoff;
static avr_irq_t *uart_in;
static avr_cycle_count_t byte_cycles;

static volatile sig_atomic_t g_stop, g_dump, g_period_reset;
static avr_cycle_count_t period_epoch; /* step periods are measured from edges after this */
static const char *stats_path;
static const char *board_name;

static void on_signal(int sig)
{
    if (sig == SIGUSR1) {
        g_dump = 1;
    } else if (sig == SIGUSR2) {
        g_period_reset = 1;
    } else {
        g_stop = 1;
    }
}

static void on_step(struct avr_irq_t *irq, uint32_t value, void *param)
{
    struct motor_stats *m = &mot[(intptr_t)param];
    int v = value ? 1 : 0;
    if (v == m->level) {
        return;
    }
    avr_cycle_count_t now = avr->cycle;
    if (v) {
        if (m->rising > 0) {
            int64_t low = (int64_t)(now - m->last_fall);
            if (m->min_low < 0 || low < m->min_low) m->min_low = low;
        }
        if (m->last_dir_change && (m->rising == 0 || m->last_dir_change > m->last_rise)) {
            int64_t setup = (int64_t)(now - m->last_dir_change);
            if (m->min_dir_setup < 0 || setup < m->min_dir_setup) m->min_dir_setup = setup;
        }
        if (m->rising > 0 && m->last_rise >= period_epoch) {
            int64_t period = (int64_t)(now - m->last_rise);
            if (m->periods == 0 || period < m->min_period) m->min_period = period;
            if (m->periods == 0 || period > m->max_period) m->max_period = period;
            m->periods++;
        }
        if (m->rising == 0) m->first_edge = now;
        m->rising++;
        m->position += m->dir ? -1 : 1;
        m->last_rise = now;
        m->last_edge = now;
    } else if (m->rising > 0) {
        int64_t high = (int64_t)(now - m->last_rise);
        if (m->min_high < 0 || high < m->min_high) m->min_high = high;
        m->last_fall = now;
    }
    m->level = v;
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param)
{
    struct motor_stats *m = &mot[(intptr_t)param];
    int v = value ? 1 : 0;
    if (v != m->dir) {
        m->dir = v;
        m->last_dir_change = avr->cycle;
    }
}

static void on_en(struct avr_irq_t *irq, uint32_t value, void *param)
{
    int v = value ? 1 : 0;
    if (v != en_level) {
        if (en_level >= 0) en_changes++;
        en_level = v;
    }
}

static void on_isr(struct avr_irq_t *irq, uint32_t value, void *param)
{
    if (value && !isr_in) {
        isr_in = 1;
        isr_enter = avr->cycle;
    } else if (!value && isr_in) {
        isr_in = 0;
        int64_t d = (int64_t)(avr->cycle - isr_enter);
        isr_count++;
        isr_cycles += (uint64_t)d;
        if (d > isr_max) isr_max = d;
    }
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    tx_bytes++;
    if (txq_len < sizeof(txq)) {
        txq[txq_len++] = (uint8_t)value;
    } else {
        tx_dropped++;
    }
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param) { uart_xoff = value != 0; }
static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param) { uart_xoff = 0; }

/* One byte from the host per byte time on the wire. */
static avr_cycle_count_t feed_uart(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    if (!uart_xoff && rxq_tail != rxq_head) {
        uint8_t b = rxq[rxq_tail];
        rxq_tail = (rxq_tail + 1) % sizeof(rxq);
        rx_bytes++;
        last_rx_cycle = a->cycle;
        avr_raise_irq(uart_in, b);
    }
    return when + byte_cycles;
}

/* simavr's default sleep callback usleep()s; this runner paces itself instead. */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long) {}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void write_stats(double wall_elapsed, int realtime)
{
    if (!stats_path) return;
    char tmp[4096];
    snprintf(tmp, sizeof(tmp), "%s.tmp", stats_path);
    FILE *f = fopen(tmp, "w");
    if (!f) return;
    fprintf(f, "{\"board\": \"%s\", \"frequency_hz\": %u, \"cycle\": %llu, \"wall_s\": %.3f, "
               "\"realtime\": %s,\n \"motors\": [", board_name, avr->frequency,
            (unsigned long long)avr->cycle, wall_elapsed, realtime ? "true" : "false");
    for (int i = 0; i < NMOTORS; i++) {
        struct motor_stats *m = &mot[i];
        fprintf(f, "%s\n  {\"rising\": %llu, \"position\": %lld, \"min_high_cycles\": %lld, "
                   "\"min_low_cycles\": %lld, \"min_dir_setup_cycles\": %lld, "
                   "\"first_edge_cycle\": %llu, \"last_edge_cycle\": %llu, \"dir\": %d, "
                   "\"periods\": %llu, \"min_period_cycles\": %lld, "
                   "\"max_period_cycles\": %lld}",
                i ? "," : "", (unsigned long long)m->rising, (long long)m->position,
                (long long)m->min_high, (long long)m->min_low, (long long)m->min_dir_setup,
                (unsigned long long)m->first_edge, (unsigned long long)m->last_edge, m->dir,
                (unsigned long long)m->periods, (long long)(m->periods ? m->min_period : -1),
                (long long)(m->periods ? m->max_period : -1));
    }
    fprintf(f, "],\n \"enable_level\": %d, \"enable_changes\": %llu,\n"
               " \"step_isr\": {\"count\": %llu, \"cycles\": %llu, \"max_cycles\": %lld},\n"
               " \"sleep_cycles\": %llu,\n"
               " \"uart\": {\"rx_bytes\": %llu, \"rx_dropped\": %llu, \"tx_bytes\": %llu, "
               "\"tx_dropped\": %llu, "
               "\"last_rx_cycle\": %llu}}\n",
            en_level, (unsigned long long)en_changes, (unsigned long long)isr_count,
            (unsigned long long)isr_cycles, (long long)isr_max,
            (unsigned long long)sleep_cycles, (unsigned long long)rx_bytes,
            (unsigned long long)rx_dropped, (unsigned long long)tx_bytes, (unsigned long long)tx_dropped,
            (unsigned long long)last_rx_cycle);
    fclose(f);
    rename(tmp, stats_path);
}

static void connect_pin(struct pin p, avr_irq_notify_t fn, intptr_t param)
{
    avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.port), p.bit);
    if (!irq) {
        fprintf(stderr, "apf_simavr: no port %c on this MCU\n", p.port);
        exit(2);
    }
    avr_irq_register_notify(irq, fn, (void *)param);
}

int main(int argc, char **argv)
{
    /* Never outlive the test or bench that started us. */
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() == 1) {
        return 1;
    }
    const struct board *bd = &boards[0];
    uint32_t freq = 16000000u;
    const char *link = NULL;
    int realtime = 1;
    int opt;
    while ((opt = getopt(argc, argv, "b:f:l:s:r")) != -1) {
        switch (opt) {
        case 'b':
            bd = NULL;
            for (size_t i = 0; i < sizeof(boards) / sizeof(boards[0]); i++)
                if (strcmp(optarg, boards[i].name) == 0) bd = &boards[i];
            if (!bd) {
                fprintf(stderr, "apf_simavr: unknown board %s (uno, mega2560)\n", optarg);
                return 2;
            }
            break;
        case 'f': freq = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'l': link = optarg; break;
        case 's': stats_path = optarg; break;
        case 'r': realtime = 0; break;
        default:
            fprintf(stderr, "usage: %s [-b uno|mega2560] [-f HZ] [-l LINK] [-s STATS] [-r] "
                            "FIRMWARE.elf\n", argv[0]);
            return 2;
        }
    }
    if (optind >= argc) {
        fprintf(stderr, "apf_simavr: which firmware .elf?\n");
        return 2;
    }
    board_name = bd->name;
    elf_firmware_t fw;
    memset(&fw, 0, sizeof(fw));
    if (elf_read_firmware(argv[optind], &fw) != 0) {
        fprintf(stderr, "apf_simavr: cannot read %s\n", argv[optind]);
        return 1;
    }
    avr = avr_make_mcu_by_name(bd->mcu);
    if (!avr) {
        fprintf(stderr, "apf_simavr: simavr has no %s\n", bd->mcu);
        return 1;
    }
    avr_init(avr);
    avr->frequency = freq;
    avr_load_firmware(avr, &fw);
    avr->frequency = freq;
    avr->sleep = no_sleep;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xoff, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon, NULL);
    for (int i = 0; i < NMOTORS; i++) {
        mot[i].min_high = mot[i].min_low = mot[i].min_dir_setup = -1;
        connect_pin(bd->step[i], on_step, i);
        connect_pin(bd->dir[i], on_dir, i);
    }
    connect_pin(bd->en, on_en, 0);
    avr_irq_t *isr_irq = avr_get_interrupt_irq(avr, (uint8_t)bd->step_vector);
    if (isr_irq) avr_irq_register_notify(isr_irq + AVR_INT_IRQ_RUNNING, on_isr, NULL);

    int master, slave;
    char name[256];
    if (openpty(&master, &slave, name, NULL, NULL) < 0) {
        fprintf(stderr, "apf_simavr: openpty: %s\n", strerror(errno));
        return 1;
    }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    /* slave stays open here too, so the master never sees a hang-up between host sessions */
    if (link) {
        unlink(link);
        if (symlink(name, link) != 0) {
            fprintf(stderr, "apf_simavr: symlink %s: %s\n", link, strerror(errno));
            return 1;
        }
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);
    sigaction(SIGUSR2, &sa, NULL);

    byte_cycles = (avr_cycle_count_t)freq * 10u / BAUD;
    avr_cycle_timer_register(avr, byte_cycles, feed_uart, NULL);
    printf("PTY %s\n", name);
    fflush(stdout);

    const double t0 = wall_s();
    const avr_cycle_count_t stats_period = freq / 20u; /* 50 ms */
    avr_cycle_count_t next_stats = stats_period;
    int rc = 0;
    while (!g_stop) {
        for (int k = 0; k < 4000; k++) {
            avr_cycle_count_t c0 = avr->cycle;
            int sleeping = avr->state == cpu_Sleeping;
            int st = avr_run(avr);
            if (sleeping) sleep_cycles += avr->cycle - c0;
            if (st == cpu_Done || st == cpu_Crashed) {
                fprintf(stderr, "apf_simavr: AVR %s at cycle %llu (pc 0x%04x)\n",
                        st == cpu_Done ? "stopped" : "crashed",
                        (unsigned long long)avr->cycle, avr->pc);
                g_stop = 1;
                rc = 1;
                break;
            }
        }
        /* host -> AVR; like a real line, the host is never held up: bytes the AVR has no room
         * for (its UART in XOFF long enough to fill this queue) are lost and counted */
        for (;;) {
            uint8_t buf[512];
            ssize_t r = read(master, buf, sizeof(buf));
            if (r <= 0) break;
            for (ssize_t i = 0; i < r; i++) {
                size_t next = (rxq_head + 1) % sizeof(rxq);
                if (next == rxq_tail) {
                    rx_dropped++;
                    continue;
                }
                rxq[rxq_head] = buf[i];
                rxq_head = next;
            }
        }
        /* AVR -> host */
        if (txq_len) {
            ssize_t w = write(master, txq, txq_len);
            if (w > 0) {
                memmove(txq, txq + w, txq_len - (size_t)w);
                txq_len -= (size_t)w;
            }
        }
        if (g_period_reset) {
            g_period_reset = 0;
            period_epoch = avr->cycle;
            for (int i = 0; i < NMOTORS; i++) mot[i].periods = 0;
            write_stats(wall_s() - t0, realtime); /* so the caller sees it was done */
        }
        if (g_dump || avr->cycle >= next_stats) {
            g_dump = 0;
            next_stats = avr->cycle + stats_period;
            write_stats(wall_s() - t0, realtime);
        }
        if (realtime) {
            double ahead = (double)avr_cycles_to_nsec(avr, avr->cycle) * 1e-9 - (wall_s() - t0);
            if (ahead > 0.002) {
                struct pollfd pfd = {master, POLLIN, 0};
                poll(&pfd, 1, (int)(ahead * 1000.0));
            }
        }
    }
    write_stats(wall_s() - t0, realtime);
    if (link) unlink(link);
    return rc;
}
