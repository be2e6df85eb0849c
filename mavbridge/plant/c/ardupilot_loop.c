/* The ArduPilot plant's frame loop, compiled: servo packet in, one FMU step, JSON state out.

   mavbridge/plant/ardupilot.py is the reference and keeps every rule; this loop takes only the
   common frame (the next frame_count from the ArduPilot served) and hands everything else back to
   Python untouched: a first frame, a restart, another source, garbage, a low frame rate, a failed
   FMU call, a tap or the end of the flight due. It calls the FMU's fmi2SetReal, fmi2DoStep and
   fmi2GetReal through the pointers fmpy loaded, so it serves quad.fmu and quad_native.fmu alike.
   Every number it sends is formatted as ardupilot.py formats it, byte for byte.

   POSIX only (poll, recvfrom, sendto); built by frameloop.py on first use with the system's cc. */

#include <errno.h>
#include <float.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*do_step_fn)(void *, double, double, int);

enum { MAX_OUTPUTS = 32, LATENESS = 256, DATAGRAM = 2048, REPLY = 1024 };
enum { RECEIVE, DECODE, FMU_SET, FMU_STEP, FMU_GET, CONVERT, ENCODE, SEND, PHASES };
/* Why the loop returned. */
enum { YIELDED = 0, HANDED_BACK = 1, SET_FAILED = 2, STEP_FAILED = 3, GET_FAILED = 4, HELD = 5 };
/* Positions in json_index: ardupilot.py's ACC_X .. QZ. */
enum { ACC_X, ACC_Y, ACC_Z, GYRO_X, GYRO_Y, GYRO_Z, X, Y, Z, VX, VY, VZ, QW, QX, QY, QZ, JSON_VALUES };

/* Mirrored field for field by frameloop.py's LoopState (ctypes). */
typedef struct {
    /* set once */
    int fd;
    void *component;
    set_real_fn set_real;
    do_step_fn do_step;
    get_real_fn get_real;
    unsigned int in_refs[4];
    unsigned int out_refs[MAX_OUTPUTS];
    int n_out;
    int motor_map[4];              /* servo output i drives FMU rotor motor_map[i] (1-based) */
    int json_index[JSON_VALUES];   /* where acc_x .. qz are in out[] */
    double step_size;
    double poll_before_blocking;   /* s of polling (yielding the core) before blocking */
    int block;                     /* 0: serve what is there and return (other vehicles share the loop) */
    /* the vehicle's state: Python writes it before a call and reads it after */
    double origin;
    int64_t n;                     /* the FMU host's steps: its time is origin + n * step_size */
    int64_t last_count;            /* -1: no frame answered in this flight */
    uint32_t peer_addr;            /* network order */
    uint16_t peer_port;            /* network order */
    int has_peer;
    double min_rate;               /* Hz: a lower frame_rate goes to Python (it warns once) */
    double motors[4];
    double applied[4];
    int armed;
    double out[MAX_OUTPUTS];
    double last_heard;             /* CLOCK_MONOTONIC s of the peer's last frame */
    char reply[REPLY];
    int reply_len;
    /* pacing: clock.Pacer's start, n and period (0: unpaced) */
    double pace_start;
    int64_t pace_n;
    double period;
    double slack;
    double max_lag;
    int64_t resyncs;
    double lateness[LATENESS];
    int n_lateness;
    /* when to return: after a step that reaches yield_sim, or at yield_wall */
    double yield_sim;
    double yield_wall;
    /* this call's account */
    int64_t frames;
    int64_t resends;
    int64_t missed;
    int64_t send_errors;
    double phase[PHASES];
    double waited;
    int fmi_status;
    int held;                      /* the next frame waits in datagram[] for its deadline */
    double due_at;
    unsigned char datagram[DATAGRAM];
    int datagram_len;
    uint32_t from_addr;
    uint16_t from_port;
} loop_state;

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double lap(loop_state *s, int phase, double mark) {
    double t = now_s();
    s->phase[phase] += t - mark;
    return t;
}

static unsigned read_u16(const unsigned char *p) { return (unsigned)p[0] | (unsigned)p[1] << 8; }

static uint32_t read_u32(const unsigned char *p) {
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* printf's %.9g and %.9f are exact but slow (~0.5 us a number, 17 a frame). These round in long
   double instead and give the same text, except near a tie of the last digit, where the rounding
   error could decide: there (and for anything unusual) they leave it to snprintf. */
#define TIE_MARGIN 1e-6L

#if LDBL_MANT_DIG >= 64
enum { POWERS = 40 };
/* 10^k for |k| <= POWERS: exact up to 10^27, else within half an ulp of long double */
static long double power_of_ten(int k) {
    static long double table[2 * POWERS + 1];
    static int filled = 0;
    if (!filled) {
        long double p = 1.0L;
        for (int j = 0; j <= POWERS; j++, p *= 10.0L) {
            table[POWERS + j] = p;
            table[POWERS - j] = 1.0L / p;
        }
        filled = 1;
    }
    return table[POWERS + k];
}
#endif

static int digits_of(char *at, uint64_t value, int count) {
    for (int k = count - 1; k >= 0; k--, value /= 10)
        at[k] = (char)('0' + value % 10);
    return count;
}

static int fast_g9(char *at, double x) {
#if LDBL_MANT_DIG < 64
    (void)at; (void)x;
    return -1;
#else
    if (x == 0.0)  /* at rest on the ground most numbers are */
        return signbit(x) ? (memcpy(at, "-0", 3), 2) : (memcpy(at, "0", 2), 1);
    if (!isfinite(x))
        return -1;
    long double a = fabsl((long double)x);
    int e = (int)floor(log10(fabs(x)));
    if (e < -POWERS + 10 || e > POWERS)
        return -1;
    long double scaled = a * power_of_ten(8 - e);
    if (scaled >= 1e9L) { e += 1; scaled = a * power_of_ten(8 - e); }
    if (scaled < 1e8L) { e -= 1; scaled = a * power_of_ten(8 - e); }
    long double low = floorl(scaled);
    if (fabsl(scaled - low - 0.5L) < TIE_MARGIN || scaled < 1e8L || scaled >= 1e9L)
        return -1;
    uint64_t m = (uint64_t)low + (scaled - low > 0.5L);
    if (m == 1000000000u) { m = 100000000u; e += 1; }
    char digits[9];
    digits_of(digits, m, 9);
    int significant = 9;
    while (significant > 1 && digits[significant - 1] == '0')
        significant--;
    int n = 0;
    if (x < 0.0)
        at[n++] = '-';
    if (e >= -4 && e < 9) {
        if (e < 0) {
            at[n++] = '0';
            at[n++] = '.';
            for (int k = 0; k < -e - 1; k++)
                at[n++] = '0';
            memcpy(at + n, digits, (size_t)significant);
            n += significant;
        } else {
            int whole = e + 1;
            memcpy(at + n, digits, (size_t)whole);
            n += whole;
            if (significant > whole) {
                at[n++] = '.';
                memcpy(at + n, digits + whole, (size_t)(significant - whole));
                n += significant - whole;
            }
        }
    } else {
        at[n++] = digits[0];
        if (significant > 1) {
            at[n++] = '.';
            memcpy(at + n, digits + 1, (size_t)(significant - 1));
            n += significant - 1;
        }
        at[n++] = 'e';
        at[n++] = e < 0 ? '-' : '+';
        int magnitude = e < 0 ? -e : e;
        n += digits_of(at + n, (uint64_t)magnitude, magnitude >= 100 ? 3 : 2);
    }
    at[n] = '\0';
    return n;
#endif
}

static int fast_f9(char *at, double x) {
#if LDBL_MANT_DIG < 64
    (void)at; (void)x;
    return -1;
#else
    if (!(x >= 0.0 && x < 1e6) || signbit(x))
        return -1;
    long double scaled = (long double)x * 1e9L, low = floorl(scaled);
    if (fabsl(scaled - low - 0.5L) < TIE_MARGIN)
        return -1;
    uint64_t m = (uint64_t)low + (scaled - low > 0.5L), whole = m / 1000000000u;
    int n = 0;
    char integer[8];
    int length = 0;
    do {
        integer[length++] = (char)('0' + whole % 10);
        whole /= 10;
    } while (whole);
    while (length)
        at[n++] = integer[--length];
    at[n++] = '.';
    n += digits_of(at + n, m % 1000000000u, 9);
    at[n] = '\0';
    return n;
#endif
}

/* Python's '%.9g' % x and '%.9f' % x: C's, except that NaN never carries a sign there. */
static int put_number(char *at, size_t room, const char *format, double x) {
    if (room > 32) {
        int n = format[3] == 'g' ? fast_g9(at, x) : fast_f9(at, x);
        if (n >= 0)
            return n;
    }
    if (isnan(x))
        return snprintf(at, room, "nan");
    return snprintf(at, room, format, x);
}

/* ardupilot.py's state_fields and state_json: the compact JSON frame, no_time_sync set. */
static int state_json(loop_state *s, double timestamp, char *buf, size_t room) {
    const double *v = s->out;
    const int *i = s->json_index;
    double sq = sqrt(0.5);
    double qw = v[i[QW]], qx = v[i[QX]], qy = v[i[QY]], qz = v[i[QZ]];
    double aw = -sq * qx - sq * qy, ax = sq * qw + sq * qz, ay = sq * qw - sq * qz, az = sq * qy - sq * qx;
    double numbers[16] = {v[i[GYRO_X]], -v[i[GYRO_Y]], -v[i[GYRO_Z]], v[i[ACC_X]], -v[i[ACC_Y]], -v[i[ACC_Z]],
                          v[i[Y]], v[i[X]], -v[i[Z]], v[i[VY]], v[i[VX]], -v[i[VZ]], -ax, aw, az, -ay};
    static const char *between[16] = {",\"imu\":{\"gyro\":[", ",", ",", "],\"accel_body\":[", ",", ",",
                                      "]},\"position\":[", ",", ",", "],\"velocity\":[", ",", ",",
                                      "],\"quaternion\":[", ",", ",", ","};
    size_t used = (size_t)snprintf(buf, room, "\n{\"timestamp\":");
    used += (size_t)put_number(buf + used, room - used, "%.9f", timestamp);
    for (int k = 0; k < 16 && used < room; k++) {
        used += (size_t)snprintf(buf + used, room - used, "%s", between[k]);
        if (used < room)
            used += (size_t)put_number(buf + used, room - used, "%.9g", numbers[k]);
    }
    if (used < room)
        used += (size_t)snprintf(buf + used, room - used, "],\"no_time_sync\":1}\n");
    return used < room ? (int)used : -1;
}

/* Waits until the socket is readable: polls for poll_before_blocking s (yielding the core), then
   blocks, until yield_wall at most; with block = 0 it only looks. 0 when nothing came. */
static int wait_readable(loop_state *s) {
    double began = now_s(), polling_until = began + s->poll_before_blocking;
    struct pollfd p = {s->fd, POLLIN, 0};
    int ready;
    for (;;) {
        ready = poll(&p, 1, 0);
        if (ready > 0 || !s->block)
            break;
        double t = now_s();
        if (t >= s->yield_wall)
            break;
        if (t < polling_until) {
            sched_yield();
            continue;
        }
        double left_ms = (s->yield_wall - t) * 1e3;
        ready = poll(&p, 1, left_ms < 1.0 ? 1 : (int)left_ms);
        if (ready > 0 || (ready < 0 && errno != EINTR))
            break;
    }
    s->waited += now_s() - began;
    return ready > 0;
}

/* The last reply, to the ArduPilot served. */
static void send_reply(loop_state *s) {
    struct sockaddr_in to = {0};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = s->peer_addr;
    to.sin_port = s->peer_port;
    if (sendto(s->fd, s->reply, (size_t)s->reply_len, 0, (struct sockaddr *)&to, sizeof to) < 0)
        s->send_errors += 1;
}

/* Answers the frame in datagram[]: set the motors (when they changed), step, read, reply. */
static int answer(loop_state *s, double mark) {
    const unsigned char *d = s->datagram;
    double motors[4] = {0.0, 0.0, 0.0, 0.0};
    int changed = 0;
    s->last_count = read_u32(d + 4);
    s->armed = read_u16(d + 8) > 1000 || read_u16(d + 10) > 1000 || read_u16(d + 12) > 1000 ||
               read_u16(d + 14) > 1000;
    for (int output = 0; output < 4; output++) {
        double c = ((double)read_u16(d + 8 + 2 * output) - 1000.0) / 1000.0;
        motors[s->motor_map[output] - 1] = fmin(1.0, c > 0.0 ? c : 0.0);
    }
    for (int k = 0; k < 4; k++) {
        changed |= motors[k] != s->applied[k];
        s->motors[k] = motors[k];
    }
    mark = lap(s, DECODE, mark);
    if (changed) {
        s->fmi_status = s->set_real(s->component, s->in_refs, 4, motors);
        if (s->fmi_status > 1)
            return SET_FAILED;
        memcpy(s->applied, motors, sizeof motors);
    }
    mark = lap(s, FMU_SET, mark);
    s->fmi_status = s->do_step(s->component, s->origin + (double)s->n * s->step_size, s->step_size, 1);
    if (s->fmi_status > 1)
        return STEP_FAILED;
    s->n += 1;
    mark = lap(s, FMU_STEP, mark);
    s->fmi_status = s->get_real(s->component, s->out_refs, (size_t)s->n_out, s->out);
    if (s->fmi_status > 1)
        return GET_FAILED;
    mark = lap(s, FMU_GET, mark);
    int length = state_json(s, s->origin + (double)s->n * s->step_size, s->reply, REPLY);
    mark = lap(s, CONVERT, mark);  /* conversion and encoding are one pass here */
    if (length < 0)
        return HANDED_BACK;  /* cannot happen for 17 numbers; Python would say what is wrong */
    s->reply_len = length;
    send_reply(s);
    lap(s, SEND, mark);
    s->frames += 1;
    return -1;
}

/* clock.Pacer.stepped for the step due now. */
static void paced(loop_state *s, double began) {
    if (s->period > 0.0) {
        double late = began - (s->pace_start + (double)s->pace_n * s->period);
        if (late > s->max_lag) {
            s->resyncs += 1;
            s->pace_start = began - (double)s->pace_n * s->period;
            late = 0.0;
        }
        s->lateness[s->n_lateness++] = late;
    }
    s->pace_n += 1;
}

/* Serves frames until Python is needed; returns why (YIELDED, HANDED_BACK, ..., HELD). */
int ardupilot_serve(loop_state *s) {
    s->frames = s->resends = s->missed = s->send_errors = s->resyncs = 0;
    s->n_lateness = 0;
    s->waited = 0.0;
    for (int k = 0; k < PHASES; k++)
        s->phase[k] = 0.0;
    for (;;) {
        double mark;
        if (!s->held) {
            if (!wait_readable(s))
                return YIELDED;
            mark = now_s();
            struct sockaddr_in from;
            socklen_t from_len = sizeof from;
            ssize_t got = recvfrom(s->fd, s->datagram, DATAGRAM, MSG_DONTWAIT, (struct sockaddr *)&from, &from_len);
            mark = lap(s, RECEIVE, mark);
            if (got < 0)
                continue;  /* nothing after all, or an ICMP error from a SITL that has gone */
            s->datagram_len = (int)got;
            s->from_addr = from.sin_addr.s_addr;
            s->from_port = from.sin_port;
            const unsigned char *d = s->datagram;
            unsigned magic = got >= 8 ? read_u16(d) : 0, rate = got >= 8 ? read_u16(d + 2) : 0;
            int servo = (got == 40 && magic == 18458) || (got == 72 && magic == 29569);
            int from_peer = s->has_peer && from.sin_family == AF_INET && from.sin_addr.s_addr == s->peer_addr &&
                            from.sin_port == s->peer_port;
            if (!servo || rate == 0 || !from_peer || s->last_count < 0 || rate < s->min_rate)
                return HANDED_BACK;
            int64_t count = read_u32(d + 4);
            if (count < s->last_count)
                return HANDED_BACK;  /* a restart */
            s->last_heard = mark;
            if (count == s->last_count) {
                s->resends += 1;  /* ArduPilot did not take the reply: the same answer again */
                send_reply(s);
                lap(s, DECODE, mark);
                continue;
            }
            if (count > s->last_count + 1)
                s->missed += count - s->last_count - 1;
            s->held = 1;
            mark = lap(s, DECODE, mark);
        } else {
            mark = now_s();
        }
        /* vehicle.py's due(): unpaced, or within slack of the deadline */
        if (s->period > 0.0) {
            double deadline = s->pace_start + (double)s->pace_n * s->period;
            if (mark < deadline - s->slack) {
                s->due_at = deadline;
                return HELD;
            }
        }
        s->held = 0;
        int failed = answer(s, mark);
        if (failed >= 0)
            return failed;
        paced(s, mark);
        if (s->origin + (double)s->n * s->step_size >= s->yield_sim || s->n_lateness == LATENESS ||
            now_s() >= s->yield_wall)
            return YIELDED;
    }
}

/* The struct's size, so that Python can tell a stale build of this file. */
size_t ardupilot_state_size(void) { return sizeof(loop_state); }

/* One number as the JSON frame writes it ('%.9f' if fixed, else '%.9g'), for the tests. */
int ardupilot_number(double x, int fixed, char *out, int room) {
    return put_number(out, (size_t)room, fixed ? "%.9f" : "%.9g", x);
}
