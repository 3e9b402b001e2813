/*
 * Replays a recorded log through indoornav's C interface the way an app feeds live sensors, and prints the
 * trajectory as the CSV that `indoornav locate SITE.db LOG --strategy STRATEGY --out FILE.csv` writes
 * (same columns, numbers in Python's shortest round-trip form).
 *
 *   replay [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]
 *
 * The log stream (indoornav_log_*) hands out the events in the order the batch replay pushes them, plus
 * the known start (`--init truth`) and the gyro kind. With `--init none`, the default as in `indoornav
 * locate`, the engine gets no start pose and starts itself. Everything else is what an app does:
 * push, read the epochs now and then, finish, free.
 *
 * Build: see scripts/replay-via.sh (gcc -std=c11 -ffp-contract=off ... -lindoornav_ffi).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "indoornav.h"

static const char *COLUMNS = "kind,t_s,unix_time_s,x_m,y_m,floor,heading_rad,cov_ee_m2,cov_en_m2,cov_nn_m2";

/* Stops with the library's message after a failed call. */
static void check(int32_t status, const char *what) {
    if (status < 0) {
        fprintf(stderr, "replay: %s failed (%s): %s\n", what, indoornav_status_name(status),
                indoornav_last_error_message());
        exit(2);
    }
}

/* A double as Python's repr() writes it: the fewest significant digits that read back to the same value,
 * fixed notation for decimal exponents -4..15, else d.ddde+XX; empty for a value that is not finite. */
static void py_repr(double v, char *out, size_t cap) {
    char sci[40];
    if (!isfinite(v)) {
        out[0] = '\0';
        return;
    }
    for (int precision = 1; precision <= 17; precision++) {
        snprintf(sci, sizeof sci, "%.*e", precision - 1, v);
        if (strtod(sci, NULL) == v) break;
    }
    /* sci is [-]d[.ddd]e(+|-)XX: split into sign, digits and exponent. */
    char digits[24];
    size_t n = 0;
    const char *p = sci;
    int negative = (*p == '-');
    if (negative) p++;
    for (; *p && *p != 'e'; p++)
        if (*p != '.') digits[n++] = *p;
    digits[n] = '\0';
    int exponent = atoi(p + 1);
    char body[64];
    size_t k = 0;
    if (exponent >= -4 && exponent < 16) {
        if (exponent >= 0) {
            for (int i = 0; i <= exponent; i++) body[k++] = (size_t)i < n ? digits[i] : '0';
            body[k++] = '.';
            if ((size_t)exponent + 1 < n)
                for (size_t i = (size_t)exponent + 1; i < n; i++) body[k++] = digits[i];
            else
                body[k++] = '0';
        } else {
            body[k++] = '0';
            body[k++] = '.';
            for (int i = 0; i < -exponent - 1; i++) body[k++] = '0';
            for (size_t i = 0; i < n; i++) body[k++] = digits[i];
        }
        body[k] = '\0';
    } else {
        k = (size_t)snprintf(body, sizeof body, "%c%s%s", digits[0], n > 1 ? "." : "", digits + 1);
        snprintf(body + k, sizeof body - k, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
    }
    snprintf(out, cap, "%s%s", negative ? "-" : "", body);
}

static const char *kind_name(int32_t kind) {
    switch (kind) {
    case INDOORNAV_EPOCH_START: return "start";
    case INDOORNAV_EPOCH_STEP: return "step";
    case INDOORNAV_EPOCH_WIFI: return "wifi";
    case INDOORNAV_EPOCH_MM: return "mm";
    default: return "";
    }
}

/* Prints every epoch waiting in the engine (an app would draw them, or read indoornav_engine_estimate). */
static void print_epochs(indoornav_engine *engine, int64_t start_unix_ns) {
    indoornav_epoch e;
    char c[9][40];
    for (;;) {
        e.struct_size = sizeof e;
        int32_t status = indoornav_engine_next_epoch(engine, &e);
        check(status, "indoornav_engine_next_epoch");
        if (status == INDOORNAV_DONE) return;
        double unix_s = start_unix_ns ? (double)start_unix_ns * 1e-9 + e.t_s : NAN;
        double v[9] = {e.t_s, unix_s, e.x_m, e.y_m, 0, e.heading_rad, e.cov_ee_m2, e.cov_en_m2, e.cov_nn_m2};
        for (int i = 0; i < 9; i++) py_repr(v[i], c[i], sizeof c[i]);
        printf("%s,%s,%s,%s,%s,%d,%s,%s,%s,%s\n", kind_name(e.kind), c[0], c[1], c[2], c[3], (int)e.floor, c[5],
               c[6], c[7], c[8]);
    }
}

static char *read_text(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        exit(2);
    }
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = malloc((size_t)size + 1);
    if (!text || fread(text, 1, (size_t)size, f) != (size_t)size) {
        fprintf(stderr, "replay: cannot read %s\n", path);
        exit(2);
    }
    text[size] = '\0';
    fclose(f);
    return text;
}

int main(int argc, char **argv) {
    const char *usage = "usage: %s [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]\n";
    int known_start = 0;
    if (argc > 2 && strcmp(argv[1], "--init") == 0) {
        if (strcmp(argv[2], "truth") != 0 && strcmp(argv[2], "none") != 0) {
            fprintf(stderr, usage, argv[0]);
            return 2;
        }
        known_start = strcmp(argv[2], "truth") == 0;
        argv[2] = argv[0];
        argv += 2;
        argc -= 2;
    }
    if (argc < 4 || argc > 5) {
        fprintf(stderr, usage, argv[0]);
        return 2;
    }
    if (indoornav_abi_version() != INDOORNAV_ABI_VERSION) {
        fprintf(stderr, "replay: library ABI %u, header ABI %u\n", indoornav_abi_version(), INDOORNAV_ABI_VERSION);
        return 2;
    }
    char *config = argc == 5 ? read_text(argv[4]) : NULL;

    indoornav_site_map *map = NULL;
    if (strcmp(argv[1], "-") != 0) check(indoornav_site_map_open(argv[1], &map), "indoornav_site_map_open");

    indoornav_log *log = NULL;
    check(indoornav_log_open(argv[2], config, &log), "indoornav_log_open");
    indoornav_log_info info = {.struct_size = sizeof info};
    check(indoornav_log_get_info(log, &info), "indoornav_log_get_info");
    indoornav_start_pose start = {.struct_size = sizeof start};
    if (known_start) check(indoornav_log_start_pose(log, &start), "indoornav_log_start_pose");

    indoornav_engine *engine = NULL;
    check(indoornav_engine_new(map, argv[3], config, known_start ? &start : NULL, &engine), "indoornav_engine_new");
    check(indoornav_engine_set_gyro_prior(engine, info.gyro_prior), "indoornav_engine_set_gyro_prior");
    /* The engine keeps what it needs from the map. */
    check(indoornav_site_map_free(map), "indoornav_site_map_free");

    puts(COLUMNS);
    indoornav_event ev = {.struct_size = sizeof ev};
    unsigned long count = 0;
    for (;;) {
        ev.struct_size = sizeof ev;
        int32_t status = indoornav_log_next(log, &ev);
        check(status, "indoornav_log_next");
        if (status == INDOORNAV_DONE) break;
        const double *v = ev.values;
        switch (ev.kind) {
        case INDOORNAV_EVENT_GYRO: status = indoornav_engine_push_gyro(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_ACCEL: status = indoornav_engine_push_accel(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_MAG: status = indoornav_engine_push_mag(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_PRESSURE: status = indoornav_engine_push_pressure(engine, ev.t_s, v[0]); break;
        case INDOORNAV_EVENT_WIFI:
            status = indoornav_engine_push_wifi(engine, ev.t_s, ev.wifi, ev.wifi_count, sizeof(indoornav_wifi_entry));
            break;
        case INDOORNAV_EVENT_BLE: status = indoornav_engine_push_ble(engine, ev.t_s, ev.ble_id, v[0]); break;
        default: fprintf(stderr, "replay: unknown event kind %d\n", (int)ev.kind); return 2;
        }
        check(status, "push");
        /* An app reads the output a few times a second, not after every sample. */
        if (++count % 1000 == 0) print_epochs(engine, info.start_unix_ns);
    }
    check(indoornav_engine_finish(engine), "indoornav_engine_finish");
    print_epochs(engine, info.start_unix_ns);

    indoornav_diagnostics d = {.struct_size = sizeof d};
    check(indoornav_engine_diagnostics(engine, &d), "indoornav_engine_diagnostics");
    fprintf(stderr, "replay: %lu events, %llu steps, WiFi %llu of %llu used, magnetic %llu of %llu used\n", count,
            (unsigned long long)d.steps, (unsigned long long)d.wifi_used, (unsigned long long)d.wifi_attempts,
            (unsigned long long)d.mm_used, (unsigned long long)d.mm_attempts);
    check(indoornav_engine_free(engine), "indoornav_engine_free");
    check(indoornav_log_free(log), "indoornav_log_free");
    free(config);
    return 0;
}
