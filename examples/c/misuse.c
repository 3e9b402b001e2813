/*
 * Misuses indoornav's C interface on purpose and checks that each mistake is an error code with a message,
 * never a crash: a NULL handle, a freed handle, a handle of the wrong kind, events out of order, NaN values,
 * a wrong map file, a bad configuration, a finished engine.
 *
 *   misuse SITE.db NOT_A_MAP
 *
 * Prints one line per case (expected and got, the message) and exits 0 when every case gave its code.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "indoornav.h"

static int failures = 0;

static void expect(const char *what, int32_t got, int32_t want) {
    int good = got == want;
    failures += !good;
    printf("%s %-44s want %-30s got %-30s | %s\n", good ? "ok  " : "FAIL", what, indoornav_status_name(want),
           indoornav_status_name(got), got < 0 ? indoornav_last_error_message() : "");
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s SITE.db NOT_A_MAP\n", argv[0]);
        return 2;
    }
    indoornav_site_map *map = NULL;
    expect("open the site map", indoornav_site_map_open(argv[1], &map), INDOORNAV_OK);

    /* A NULL handle. */
    expect("push to a NULL engine", indoornav_engine_push_accel(NULL, 0.0, 0.0, 0.0, 9.81),
           INDOORNAV_ERR_NULL_HANDLE);
    indoornav_estimate est = {.struct_size = sizeof est};
    expect("estimate of a NULL engine", indoornav_engine_estimate(NULL, &est), INDOORNAV_ERR_NULL_HANDLE);
    expect("free NULL (allowed)", indoornav_engine_free(NULL), INDOORNAV_OK);

    /* A freed handle, freed twice, and a handle of another kind. */
    indoornav_engine *engine = NULL;
    indoornav_start_pose start = {.struct_size = sizeof start, .t_s = 1.0, .position_sigma_m = NAN,
                                  .heading_sigma_rad = NAN};
    expect("create a dr engine", indoornav_engine_new(map, "dr", NULL, &start, &engine), INDOORNAV_OK);
    expect("free it", indoornav_engine_free(engine), INDOORNAV_OK);
    expect("push to the freed engine", indoornav_engine_push_gyro(engine, 1.0, 0.0, 0.0, 0.0),
           INDOORNAV_ERR_INVALID_HANDLE);
    expect("free it again", indoornav_engine_free(engine), INDOORNAV_ERR_INVALID_HANDLE);
    expect("a map where an engine belongs", indoornav_engine_flush((indoornav_engine *)map),
           INDOORNAV_ERR_INVALID_HANDLE);
    expect("a made-up handle", indoornav_engine_finish((indoornav_engine *)(uintptr_t)0x7777777),
           INDOORNAV_ERR_INVALID_HANDLE);

    /* Events out of order and NaN values, on a live engine. */
    expect("create a dr+wifi engine", indoornav_engine_new(map, "dr+wifi", NULL, NULL, &engine), INDOORNAV_OK);
    expect("accel at 10 s", indoornav_engine_push_accel(engine, 10.0, 0.0, 0.0, 9.81), INDOORNAV_OK);
    expect("accel at 9.5 s (within the window)", indoornav_engine_push_accel(engine, 9.5, 0.0, 0.0, 9.81),
           INDOORNAV_OK);
    expect("accel at 20 s", indoornav_engine_push_accel(engine, 20.0, 0.0, 0.0, 9.81), INDOORNAV_OK);
    expect("accel at 8 s (too late)", indoornav_engine_push_accel(engine, 8.0, 0.0, 0.0, 9.81),
           INDOORNAV_ERR_OUT_OF_ORDER);
    expect("accel with a NaN time", indoornav_engine_push_accel(engine, NAN, 0.0, 0.0, 9.81),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("gyro with a NaN value", indoornav_engine_push_gyro(engine, 21.0, NAN, 0.0, 0.0),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("magnetometer with an infinite value", indoornav_engine_push_mag(engine, 21.0, 20.0, INFINITY, -40.0),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    indoornav_wifi_entry scan[2] = {{"aa:bb:cc:dd:ee:01", -60.0, 2412.0, 21.0}, {"aa:bb:cc:dd:ee:02", NAN, 0.0, NAN}};
    expect("a scan with a NaN RSS", indoornav_engine_push_wifi(engine, 21.0, scan, 2, sizeof scan[0]),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    scan[1].bssid = NULL;
    scan[1].rss_dbm = -70.0;
    expect("a scan with a NULL BSSID", indoornav_engine_push_wifi(engine, 21.0, scan, 2, sizeof scan[0]),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("a good scan", indoornav_engine_push_wifi(engine, 21.0, scan, 1, sizeof scan[0]), INDOORNAV_OK);
    indoornav_diagnostics d = {.struct_size = sizeof d};
    expect("diagnostics", indoornav_engine_diagnostics(engine, &d), INDOORNAV_OK);
    int counted = d.refused_events == 5 && d.late_events == 1;
    failures += !counted;
    printf("%s %-44s refused %llu, late %llu\n", counted ? "ok  " : "FAIL", "5 refused and 1 late, counted",
           (unsigned long long)d.refused_events, (unsigned long long)d.late_events);
    d.struct_size = 8;
    expect("diagnostics into a too-short struct", indoornav_engine_diagnostics(engine, &d),
           INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("estimate into NULL", indoornav_engine_estimate(engine, NULL), INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("finish", indoornav_engine_finish(engine), INDOORNAV_OK);
    expect("push after finish", indoornav_engine_push_accel(engine, 30.0, 0.0, 0.0, 9.81), INDOORNAV_ERR_FINISHED);
    expect("free", indoornav_engine_free(engine), INDOORNAV_OK);

    /* Wrong files, names and configurations. */
    indoornav_site_map *wrong = NULL;
    expect("a file that is not a map", indoornav_site_map_open(argv[2], &wrong), INDOORNAV_ERR_FORMAT);
    expect("a map file that does not exist", indoornav_site_map_open("/nonexistent/site.db", &wrong),
           INDOORNAV_ERR_IO);
    expect("map bytes that are not a map", indoornav_site_map_open_bytes((const uint8_t *)"hello", 5, &wrong),
           INDOORNAV_ERR_FORMAT);
    expect("a NULL path", indoornav_site_map_open(NULL, &wrong), INDOORNAV_ERR_INVALID_ARGUMENT);
    expect("an unknown strategy", indoornav_engine_new(map, "dr+telepathy", NULL, NULL, &engine),
           INDOORNAV_ERR_UNKNOWN_STRATEGY);
    expect("a configuration out of range",
           indoornav_engine_new(map, "dr+wifi", "[fusion]\nwifi_gate_m = -1\n", NULL, &engine), INDOORNAV_ERR_CONFIG);
    expect("a WiFi strategy without a map", indoornav_engine_new(NULL, "wifi", NULL, NULL, &engine),
           INDOORNAV_ERR_INSUFFICIENT_DATA);
    indoornav_log *log = NULL;
    expect("a map opened as a log", indoornav_log_open(argv[1], NULL, &log), INDOORNAV_ERR_FORMAT);
    expect("free a map as a log", indoornav_log_free((indoornav_log *)map), INDOORNAV_ERR_INVALID_HANDLE);
    expect("free the map", indoornav_site_map_free(map), INDOORNAV_OK);
    expect("free the map again", indoornav_site_map_free(map), INDOORNAV_ERR_INVALID_HANDLE);

    printf("%s: %d failure(s)\n", failures ? "FAILED" : "all cases gave their code", failures);
    return failures ? 1 : 0;
}
