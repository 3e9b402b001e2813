/*
 * Replay speed through the C interface: the known start (indoornav_log_start_pose), then the whole walk
 * pushed event by event (as examples/c/replay.c does, epochs read every 1000 events), REPEATS times;
 * prints the fastest and the median CPU time of one replay (the process's CPU clock, so other load on a
 * shared machine counts less than in wall time): with the known start, as fusion::run_with_output does
 * it, and without (the stream alone: engine creation, every push, the reads, finish, free). The log is
 * read once before the timing. scripts/bench_ffi.sh compares both with Rust.
 *
 *   bench SITE.db LOG STRATEGY REPEATS
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "indoornav.h"

static void check(int32_t status, const char *what) {
    if (status < 0) {
        fprintf(stderr, "bench: %s: %s\n", what, indoornav_last_error_message());
        exit(2);
    }
}

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* One replay of the whole log; the number of epochs read. */
static long replay_once(indoornav_site_map *map, indoornav_log *log, const char *strategy, int32_t gyro_prior,
                        double *stream_s) {
    indoornav_engine *engine = NULL;
    indoornav_start_pose start = {.struct_size = sizeof start};
    check(indoornav_log_start_pose(log, &start), "start_pose");
    double t0 = now_s();
    check(indoornav_log_rewind(log), "rewind");
    check(indoornav_engine_new(map, strategy, NULL, &start, &engine), "engine_new");
    check(indoornav_engine_set_gyro_prior(engine, gyro_prior), "set_gyro_prior");
    indoornav_event ev;
    indoornav_epoch ep;
    long epochs = 0, count = 0;
    for (;;) {
        ev.struct_size = sizeof ev;
        int32_t s = indoornav_log_next(log, &ev);
        check(s, "log_next");
        if (s == INDOORNAV_DONE) break;
        const double *v = ev.values;
        switch (ev.kind) {
        case INDOORNAV_EVENT_GYRO: s = indoornav_engine_push_gyro(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_ACCEL: s = indoornav_engine_push_accel(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_MAG: s = indoornav_engine_push_mag(engine, ev.t_s, v[0], v[1], v[2]); break;
        case INDOORNAV_EVENT_PRESSURE: s = indoornav_engine_push_pressure(engine, ev.t_s, v[0]); break;
        case INDOORNAV_EVENT_WIFI:
            s = indoornav_engine_push_wifi(engine, ev.t_s, ev.wifi, ev.wifi_count, sizeof(indoornav_wifi_entry));
            break;
        case INDOORNAV_EVENT_BLE: s = indoornav_engine_push_ble(engine, ev.t_s, ev.ble_id, v[0]); break;
        default: break;
        }
        check(s, "push");
        if (++count % 1000 == 0)
            for (ep.struct_size = sizeof ep; indoornav_engine_next_epoch(engine, &ep) == INDOORNAV_OK;
                 ep.struct_size = sizeof ep)
                epochs++;
    }
    check(indoornav_engine_finish(engine), "finish");
    for (ep.struct_size = sizeof ep; indoornav_engine_next_epoch(engine, &ep) == INDOORNAV_OK; ep.struct_size = sizeof ep)
        epochs++;
    check(indoornav_engine_free(engine), "free");
    *stream_s = now_s() - t0;
    return epochs;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s SITE.db LOG STRATEGY REPEATS\n", argv[0]);
        return 2;
    }
    int repeats = atoi(argv[4]);
    if (repeats < 1) repeats = 1;
    indoornav_site_map *map = NULL;
    indoornav_log *log = NULL;
    check(indoornav_site_map_open(argv[1], &map), "site_map_open");
    check(indoornav_log_open(argv[2], NULL, &log), "log_open");
    indoornav_log_info info = {.struct_size = sizeof info};
    check(indoornav_log_get_info(log, &info), "log_info");
    /* A first replay prepares the map for the configuration (kept by the map handle) and warms the caches. */
    double stream;
    long epochs = replay_once(map, log, argv[3], info.gyro_prior, &stream);
    double *total = malloc(sizeof(double) * (size_t)repeats);
    double *streams = malloc(sizeof(double) * (size_t)repeats);
    for (int r = 0; r < repeats; r++) {
        double t0 = now_s();
        replay_once(map, log, argv[3], info.gyro_prior, &streams[r]);
        total[r] = now_s() - t0;
    }
    qsort(total, (size_t)repeats, sizeof total[0], by_value);
    qsort(streams, (size_t)repeats, sizeof streams[0], by_value);
    printf("c_abi strategy=%s events=%llu epochs=%ld min_ms=%.3f median_ms=%.3f\n", argv[3],
           (unsigned long long)info.event_count, epochs, 1e3 * total[0], 1e3 * total[repeats / 2]);
    printf("c_abi_stream strategy=%s min_ms=%.3f median_ms=%.3f\n", argv[3], 1e3 * streams[0],
           1e3 * streams[repeats / 2]);
    free(total);
    free(streams);
    check(indoornav_log_free(log), "log_free");
    check(indoornav_site_map_free(map), "site_map_free");
    return 0;
}
