/*
 * JNI glue of org.indoornav: each native of Native.java calls the C interface (include/indoornav.h) and
 * turns a negative status into an org.indoornav.IndoornavException carrying the code and the library's
 * message. Written over the C interface, not inside the Rust crate, so the header stays the one definition
 * of what the library does: the Java binding cannot do anything a C program cannot.
 *
 * Strings cross as UTF-16 (GetStringChars / NewString) converted here to and from UTF-8: JNI's "modified
 * UTF-8" differs from UTF-8 for NUL and characters outside the BMP, and Android's CheckJNI aborts on
 * text that is not modified UTF-8.
 */
#include <jni.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "indoornav.h"

#define PTR(type, h) ((type *)(intptr_t)(h))
#define HANDLE(p) ((jlong)(intptr_t)(p))

/* --- strings ------------------------------------------------------------------------------------------- */

/* UTF-8 from the library to a Java string (invalid bytes become U+FFFD). NULL in, NULL out. */
static jstring new_string(JNIEnv *env, const char *s) {
    if (s == NULL) return NULL;
    size_t n = strlen(s);
    jchar *u = malloc((n + 1) * sizeof(jchar)); /* one UTF-16 unit per byte at most */
    if (u == NULL) return NULL;
    static const uint32_t least[4] = {0, 0x80, 0x800, 0x10000}; /* shortest form per length */
    size_t k = 0;
    const unsigned char *p = (const unsigned char *)s;
    const unsigned char *end = p + n;
    while (p < end) {
        uint32_t c = *p;
        int extra = c < 0x80 ? 0 : (c & 0xE0) == 0xC0 ? 1 : (c & 0xF0) == 0xE0 ? 2 : (c & 0xF8) == 0xF0 ? 3 : -1;
        int valid = extra >= 0 && (size_t)(end - p) > (size_t)extra;
        if (valid) {
            c = extra == 0 ? c : c & (0x3Fu >> extra);
            for (int i = 1; i <= extra && valid; i++) {
                if ((p[i] & 0xC0) != 0x80) valid = 0;
                c = (c << 6) | (p[i] & 0x3F);
            }
        }
        if (!valid || c < least[extra] || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) {
            u[k++] = 0xFFFD;
            p++;
            continue;
        }
        p += extra + 1;
        if (c >= 0x10000) {
            c -= 0x10000;
            u[k++] = (jchar)(0xD800 + (c >> 10));
            u[k++] = (jchar)(0xDC00 + (c & 0x3FF));
        } else {
            u[k++] = (jchar)c;
        }
    }
    jstring out = (*env)->NewString(env, u, (jsize)k);
    free(u);
    return out;
}

/* A Java string as UTF-8 (malloc'ed; NULL for a null string or when out of memory, with `*failed` set for
 * the latter). Unpaired surrogates become U+FFFD. */
static char *utf8_of(JNIEnv *env, jstring s, int *failed) {
    *failed = 0;
    if (s == NULL) return NULL;
    jsize n = (*env)->GetStringLength(env, s);
    const jchar *u = (*env)->GetStringChars(env, s, NULL);
    char *out = u ? malloc((size_t)n * 3 + 1) : NULL;
    if (out == NULL) {
        if (u) (*env)->ReleaseStringChars(env, s, u);
        *failed = 1;
        return NULL;
    }
    size_t k = 0;
    for (jsize i = 0; i < n; i++) {
        uint32_t c = u[i];
        if (c >= 0xD800 && c <= 0xDBFF && i + 1 < n && u[i + 1] >= 0xDC00 && u[i + 1] <= 0xDFFF) {
            c = 0x10000 + ((c - 0xD800) << 10) + (u[i + 1] - 0xDC00);
            i++;
        } else if (c >= 0xD800 && c <= 0xDFFF) {
            c = 0xFFFD;
        }
        if (c < 0x80) {
            out[k++] = (char)c;
        } else if (c < 0x800) {
            out[k++] = (char)(0xC0 | (c >> 6));
            out[k++] = (char)(0x80 | (c & 0x3F));
        } else if (c < 0x10000) {
            out[k++] = (char)(0xE0 | (c >> 12));
            out[k++] = (char)(0x80 | ((c >> 6) & 0x3F));
            out[k++] = (char)(0x80 | (c & 0x3F));
        } else {
            out[k++] = (char)(0xF0 | (c >> 18));
            out[k++] = (char)(0x80 | ((c >> 12) & 0x3F));
            out[k++] = (char)(0x80 | ((c >> 6) & 0x3F));
            out[k++] = (char)(0x80 | (c & 0x3F));
        }
    }
    out[k] = '\0';
    (*env)->ReleaseStringChars(env, s, u);
    return out;
}

/* --- errors ---------------------------------------------------------------------------------------------- */

static void throw_exception(JNIEnv *env, int32_t status, const char *message) {
    jclass cls = (*env)->FindClass(env, "org/indoornav/IndoornavException");
    if (cls == NULL) return; /* NoClassDefFoundError is pending */
    jmethodID ctor = (*env)->GetMethodID(env, cls, "<init>", "(ILjava/lang/String;)V");
    jstring msg = ctor ? new_string(env, message) : NULL;
    if (msg == NULL) return;
    jobject ex = (*env)->NewObject(env, cls, ctor, (jint)status, msg);
    if (ex != NULL) (*env)->Throw(env, (jthrowable)ex);
}

/* True when the call succeeded; else throws the library's error and returns false. */
static int ok(JNIEnv *env, int32_t status) {
    if (status >= 0) return 1;
    throw_exception(env, status, indoornav_last_error_message());
    return 0;
}

static void out_of_memory(JNIEnv *env) {
    jclass cls = (*env)->FindClass(env, "java/lang/OutOfMemoryError");
    if (cls) (*env)->ThrowNew(env, cls, "indoornav JNI glue");
}

/* Array writes that also check the Java side passed arrays long enough (Native.java's contract). */
static void put_d(JNIEnv *env, jdoubleArray a, const double *v, jsize n) { (*env)->SetDoubleArrayRegion(env, a, 0, n, v); }
static void put_i(JNIEnv *env, jintArray a, const jint *v, jsize n) { (*env)->SetIntArrayRegion(env, a, 0, n, v); }
static void put_l(JNIEnv *env, jlongArray a, const jlong *v, jsize n) { (*env)->SetLongArrayRegion(env, a, 0, n, v); }

/* --- versions ------------------------------------------------------------------------------------------ */

JNIEXPORT jint JNICALL Java_org_indoornav_Native_abiVersion(JNIEnv *env, jclass cls) {
    (void)env, (void)cls;
    return (jint)indoornav_abi_version();
}

JNIEXPORT jstring JNICALL Java_org_indoornav_Native_version(JNIEnv *env, jclass cls) {
    (void)cls;
    return new_string(env, indoornav_version());
}

JNIEXPORT jstring JNICALL Java_org_indoornav_Native_strategyName(JNIEnv *env, jclass cls, jint index) {
    (void)cls;
    return index < 0 ? NULL : new_string(env, indoornav_strategy_name((size_t)index));
}

/* --- site maps ----------------------------------------------------------------------------------------- */

JNIEXPORT jlong JNICALL Java_org_indoornav_Native_siteMapOpen(JNIEnv *env, jclass cls, jstring path) {
    (void)cls;
    int failed;
    char *p = utf8_of(env, path, &failed);
    if (failed) return out_of_memory(env), 0;
    indoornav_site_map *map = NULL;
    int32_t status = indoornav_site_map_open(p, &map);
    free(p);
    return ok(env, status) ? HANDLE(map) : 0;
}

JNIEXPORT jlong JNICALL Java_org_indoornav_Native_siteMapOpenBytes(JNIEnv *env, jclass cls, jbyteArray bytes) {
    (void)cls;
    if (bytes == NULL) {
        throw_exception(env, INDOORNAV_ERR_INVALID_ARGUMENT, "SiteMap.fromBytes: bytes is null");
        return 0;
    }
    jsize n = (*env)->GetArrayLength(env, bytes);
    jbyte *b = (*env)->GetByteArrayElements(env, bytes, NULL);
    if (b == NULL) return 0;
    indoornav_site_map *map = NULL;
    int32_t status = indoornav_site_map_open_bytes((const uint8_t *)b, (size_t)n, &map);
    (*env)->ReleaseByteArrayElements(env, bytes, b, JNI_ABORT);
    return ok(env, status) ? HANDLE(map) : 0;
}

JNIEXPORT jstring JNICALL Java_org_indoornav_Native_siteMapInfo(JNIEnv *env, jclass cls, jlong h, jlongArray counts) {
    (void)cls;
    indoornav_site_map_info info = {.struct_size = sizeof info};
    if (!ok(env, indoornav_site_map_get_info(PTR(indoornav_site_map, h), &info))) return NULL;
    jlong c[4] = {info.floor_count, (jlong)info.ap_count, (jlong)info.wifi_rp_count, (jlong)info.mag_rp_count};
    put_l(env, counts, c, 4);
    return new_string(env, info.name);
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_siteMapFree(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_site_map_free(PTR(indoornav_site_map, h)));
}

/* --- engines ------------------------------------------------------------------------------------------- */

JNIEXPORT jlong JNICALL Java_org_indoornav_Native_engineNew(JNIEnv *env, jclass cls, jlong map, jstring strategy,
                                                            jstring config, jdoubleArray pose, jint floor) {
    (void)cls;
    int f1, f2;
    char *s = utf8_of(env, strategy, &f1);
    char *c = utf8_of(env, config, &f2);
    indoornav_start_pose start = {.struct_size = sizeof start, .floor = floor};
    if (!f1 && !f2 && pose != NULL) {
        double d[6];
        (*env)->GetDoubleArrayRegion(env, pose, 0, 6, d);
        start.t_s = d[0], start.x_m = d[1], start.y_m = d[2], start.heading_rad = d[3];
        start.position_sigma_m = d[4], start.heading_sigma_rad = d[5];
    }
    indoornav_engine *engine = NULL;
    jlong out = 0;
    if (f1 || f2) {
        out_of_memory(env);
    } else if (!(*env)->ExceptionCheck(env)) {
        int32_t status = indoornav_engine_new(PTR(indoornav_site_map, map), s, c, pose ? &start : NULL, &engine);
        out = ok(env, status) ? HANDLE(engine) : 0;
    }
    free(s);
    free(c);
    return out;
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_engineFree(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_engine_free(PTR(indoornav_engine, h)));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_engineSetGyroPrior(JNIEnv *env, jclass cls, jlong h, jint prior) {
    (void)cls;
    ok(env, indoornav_engine_set_gyro_prior(PTR(indoornav_engine, h), prior));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushAccel(JNIEnv *env, jclass cls, jlong h, jdouble t,
                                                                 jdouble x, jdouble y, jdouble z) {
    (void)cls;
    ok(env, indoornav_engine_push_accel(PTR(indoornav_engine, h), t, x, y, z));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushGyro(JNIEnv *env, jclass cls, jlong h, jdouble t, jdouble x,
                                                                jdouble y, jdouble z) {
    (void)cls;
    ok(env, indoornav_engine_push_gyro(PTR(indoornav_engine, h), t, x, y, z));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushMag(JNIEnv *env, jclass cls, jlong h, jdouble t, jdouble x,
                                                               jdouble y, jdouble z) {
    (void)cls;
    ok(env, indoornav_engine_push_mag(PTR(indoornav_engine, h), t, x, y, z));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushPressure(JNIEnv *env, jclass cls, jlong h, jdouble t,
                                                                    jdouble hpa) {
    (void)cls;
    ok(env, indoornav_engine_push_pressure(PTR(indoornav_engine, h), t, hpa));
}

/* Element k of an optional double array, or `fallback` when the array is null. */
static double opt_elem(const jdouble *a, jsize k, double fallback) { return a ? a[k] : fallback; }

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushWifi(JNIEnv *env, jclass cls, jlong h, jdouble t,
                                                                jobjectArray bssids, jdoubleArray rss,
                                                                jdoubleArray freq, jdoubleArray times) {
    (void)cls;
    if (bssids == NULL || rss == NULL) {
        throw_exception(env, INDOORNAV_ERR_INVALID_ARGUMENT, "pushWifi: bssids and rssDbm must not be null");
        return;
    }
    jsize n = (*env)->GetArrayLength(env, bssids);
    if ((*env)->GetArrayLength(env, rss) != n || (freq && (*env)->GetArrayLength(env, freq) != n) ||
        (times && (*env)->GetArrayLength(env, times) != n)) {
        throw_exception(env, INDOORNAV_ERR_INVALID_ARGUMENT, "pushWifi: the arrays differ in length");
        return;
    }
    indoornav_wifi_entry *entries = calloc((size_t)n + 1, sizeof *entries);
    char **names = calloc((size_t)n + 1, sizeof *names);
    jdouble *r = (*env)->GetDoubleArrayElements(env, rss, NULL);
    jdouble *f = freq ? (*env)->GetDoubleArrayElements(env, freq, NULL) : NULL;
    jdouble *ts = times ? (*env)->GetDoubleArrayElements(env, times, NULL) : NULL;
    int failed = entries == NULL || names == NULL || r == NULL || (freq && f == NULL) || (times && ts == NULL);
    for (jsize k = 0; k < n && !failed; k++) {
        jstring b = (jstring)(*env)->GetObjectArrayElement(env, bssids, k);
        names[k] = utf8_of(env, b, &failed);
        if (b) (*env)->DeleteLocalRef(env, b);
        entries[k].bssid = names[k]; /* a null BSSID stays NULL: the library refuses the scan */
        entries[k].rss_dbm = r[k];
        entries[k].frequency_mhz = opt_elem(f, k, 0.0);
        entries[k].t_s = opt_elem(ts, k, NAN);
    }
    if (failed) {
        if (!(*env)->ExceptionCheck(env)) out_of_memory(env);
    } else {
        ok(env, indoornav_engine_push_wifi(PTR(indoornav_engine, h), t, entries, (size_t)n, sizeof *entries));
    }
    if (r) (*env)->ReleaseDoubleArrayElements(env, rss, r, JNI_ABORT);
    if (f) (*env)->ReleaseDoubleArrayElements(env, freq, f, JNI_ABORT);
    if (ts) (*env)->ReleaseDoubleArrayElements(env, times, ts, JNI_ABORT);
    for (jsize k = 0; names && k < n; k++) free(names[k]);
    free(names);
    free(entries);
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_enginePushBle(JNIEnv *env, jclass cls, jlong h, jdouble t,
                                                               jstring id, jdouble rss) {
    (void)cls;
    int failed;
    char *b = utf8_of(env, id, &failed);
    if (failed) {
        out_of_memory(env);
        return;
    }
    ok(env, indoornav_engine_push_ble(PTR(indoornav_engine, h), t, b, rss));
    free(b);
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_engineFlush(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_engine_flush(PTR(indoornav_engine, h)));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_engineFinish(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_engine_finish(PTR(indoornav_engine, h)));
}

JNIEXPORT jboolean JNICALL Java_org_indoornav_Native_engineEstimate(JNIEnv *env, jclass cls, jlong h, jdoubleArray d,
                                                                    jintArray i) {
    (void)cls;
    indoornav_estimate e = {.struct_size = sizeof e};
    int32_t status = indoornav_engine_estimate(PTR(indoornav_engine, h), &e);
    if (!ok(env, status) || status == INDOORNAV_DONE) return JNI_FALSE;
    double v[11] = {e.t_s,      e.x_m,     e.y_m,   e.heading_rad,      e.cov_ee_m2,     e.cov_en_m2,
                    e.cov_nn_m2, e.now_s,  e.since_fix_s, e.wifi_last_used_s, e.mm_last_used_s};
    jint k[5] = {e.mode, e.floor, e.kind, (jint)e.conditions, (jint)e.sources_used};
    put_d(env, d, v, 11);
    put_i(env, i, k, 5);
    return JNI_TRUE;
}

JNIEXPORT jboolean JNICALL Java_org_indoornav_Native_engineNextEpoch(JNIEnv *env, jclass cls, jlong h, jdoubleArray d,
                                                                     jintArray i) {
    (void)cls;
    indoornav_epoch e = {.struct_size = sizeof e};
    int32_t status = indoornav_engine_next_epoch(PTR(indoornav_engine, h), &e);
    if (!ok(env, status) || status == INDOORNAV_DONE) return JNI_FALSE;
    double v[7] = {e.t_s, e.x_m, e.y_m, e.heading_rad, e.cov_ee_m2, e.cov_en_m2, e.cov_nn_m2};
    jint k[2] = {e.kind, e.floor};
    put_d(env, d, v, 7);
    put_i(env, i, k, 2);
    return JNI_TRUE;
}

JNIEXPORT jstring JNICALL Java_org_indoornav_Native_engineNextFix(JNIEnv *env, jclass cls, jlong h, jdoubleArray d,
                                                                  jintArray i) {
    (void)cls;
    indoornav_fix f = {.struct_size = sizeof f};
    int32_t status = indoornav_engine_next_fix(PTR(indoornav_engine, h), &f);
    if (!ok(env, status) || status == INDOORNAV_DONE) return NULL;
    double v[6] = {f.t_s, f.x_m, f.y_m, f.sigma_m, f.innovation_m, f.cost};
    jint k[2] = {f.source, f.used};
    put_d(env, d, v, 6);
    put_i(env, i, k, 2);
    return new_string(env, f.reason);
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_engineDiagnostics(JNIEnv *env, jclass cls, jlong h, jlongArray counts,
                                                                   jdoubleArray d, jintArray i, jobjectArray reasons) {
    (void)cls;
    indoornav_diagnostics g = {.struct_size = sizeof g};
    if (!ok(env, indoornav_engine_diagnostics(PTR(indoornav_engine, h), &g))) return;
    jlong c[22] = {(jlong)g.accel_events,      (jlong)g.gyro_events,       (jlong)g.mag_events,
                   (jlong)g.wifi_events,       (jlong)g.pressure_events,   (jlong)g.ble_events,
                   (jlong)g.refused_events,    (jlong)g.late_events,       (jlong)g.reordered_events,
                   (jlong)g.overflow_events,   (jlong)g.steps,             (jlong)g.wifi_attempts,
                   (jlong)g.wifi_used,         (jlong)g.mm_attempts,       (jlong)g.mm_used,
                   (jlong)g.dr_only_spans,     (jlong)g.recoveries,        (jlong)g.resets,
                   (jlong)g.outside_map_steps, (jlong)g.mag_saturated,     (jlong)g.mag_missing,
                   (jlong)g.output_dropped};
    double v[4] = {g.aligned_at_s, g.started_at_s, g.last_pressure_hpa, g.last_search_radius_m};
    jint k[2] = {g.start_kind, (jint)g.conditions_seen};
    put_l(env, counts, c, 22);
    put_d(env, d, v, 4);
    put_i(env, i, k, 2);
    const char *r[2] = {g.wifi_last_reason, g.mm_last_reason};
    for (int j = 0; j < 2 && !(*env)->ExceptionCheck(env); j++) {
        jstring s = new_string(env, r[j]);
        (*env)->SetObjectArrayElement(env, reasons, j, s);
        if (s) (*env)->DeleteLocalRef(env, s);
    }
}

JNIEXPORT jstring JNICALL Java_org_indoornav_Native_engineDiagnosticsJson(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    indoornav_engine *engine = PTR(indoornav_engine, h);
    size_t len = 0;
    int32_t status = indoornav_engine_diagnostics_json(engine, NULL, 0, &len);
    if (status != INDOORNAV_ERR_BUFFER_TOO_SMALL) return ok(env, status), NULL;
    char *buf = malloc(len + 1);
    if (buf == NULL) return out_of_memory(env), NULL;
    jstring out = NULL;
    if (ok(env, indoornav_engine_diagnostics_json(engine, buf, len + 1, &len))) out = new_string(env, buf);
    free(buf);
    return out;
}

/* --- logs ---------------------------------------------------------------------------------------------- */

JNIEXPORT jlong JNICALL Java_org_indoornav_Native_logOpen(JNIEnv *env, jclass cls, jstring path, jstring config) {
    (void)cls;
    int f1, f2;
    char *p = utf8_of(env, path, &f1);
    char *c = utf8_of(env, config, &f2);
    jlong out = 0;
    if (f1 || f2) {
        out_of_memory(env);
    } else {
        indoornav_log *log = NULL;
        out = ok(env, indoornav_log_open(p, c, &log)) ? HANDLE(log) : 0;
    }
    free(p);
    free(c);
    return out;
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_logInfo(JNIEnv *env, jclass cls, jlong h, jlongArray l, jdoubleArray d,
                                                         jintArray i, jobjectArray s) {
    (void)cls;
    indoornav_log_info info = {.struct_size = sizeof info};
    if (!ok(env, indoornav_log_get_info(PTR(indoornav_log, h), &info))) return;
    jlong lv[3] = {(jlong)info.start_unix_ns, (jlong)info.event_count, (jlong)info.truth_points};
    jint iv[1] = {info.gyro_prior};
    put_l(env, l, lv, 3);
    put_d(env, d, &info.duration_s, 1);
    put_i(env, i, iv, 1);
    const char *sv[2] = {info.device, info.format};
    for (int j = 0; j < 2 && !(*env)->ExceptionCheck(env); j++) {
        jstring str = new_string(env, sv[j]);
        (*env)->SetObjectArrayElement(env, s, j, str);
        if (str) (*env)->DeleteLocalRef(env, str);
    }
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_logStartPose(JNIEnv *env, jclass cls, jlong h, jdoubleArray d,
                                                              jintArray i) {
    (void)cls;
    indoornav_start_pose p = {.struct_size = sizeof p};
    if (!ok(env, indoornav_log_start_pose(PTR(indoornav_log, h), &p))) return;
    double v[6] = {p.t_s, p.x_m, p.y_m, p.heading_rad, p.position_sigma_m, p.heading_sigma_rad};
    jint k[1] = {p.floor};
    put_d(env, d, v, 6);
    put_i(env, i, k, 1);
}

/* A WiFi event's entries as {String[] bssids, double[] rss, double[] frequency, double[] time}. */
static jobjectArray wifi_entries(JNIEnv *env, const indoornav_event *ev) {
    jsize n = (jsize)ev->wifi_count;
    jclass object = (*env)->FindClass(env, "java/lang/Object");
    jclass string = (*env)->FindClass(env, "java/lang/String");
    if (object == NULL || string == NULL) return NULL;
    jobjectArray out = (*env)->NewObjectArray(env, 4, object, NULL);
    jobjectArray names = (*env)->NewObjectArray(env, n, string, NULL);
    jdoubleArray arrays[3] = {(*env)->NewDoubleArray(env, n), (*env)->NewDoubleArray(env, n),
                              (*env)->NewDoubleArray(env, n)};
    if (!out || !names || !arrays[0] || !arrays[1] || !arrays[2]) return NULL;
    for (jsize k = 0; k < n; k++) {
        const indoornav_wifi_entry *e = &ev->wifi[k];
        jstring b = new_string(env, e->bssid);
        if (b == NULL) return NULL;
        (*env)->SetObjectArrayElement(env, names, k, b);
        (*env)->DeleteLocalRef(env, b);
        (*env)->SetDoubleArrayRegion(env, arrays[0], k, 1, &e->rss_dbm);
        (*env)->SetDoubleArrayRegion(env, arrays[1], k, 1, &e->frequency_mhz);
        (*env)->SetDoubleArrayRegion(env, arrays[2], k, 1, &e->t_s);
    }
    (*env)->SetObjectArrayElement(env, out, 0, names);
    for (int j = 0; j < 3; j++) (*env)->SetObjectArrayElement(env, out, j + 1, arrays[j]);
    return out;
}

JNIEXPORT jint JNICALL Java_org_indoornav_Native_logNext(JNIEnv *env, jclass cls, jlong h, jdoubleArray d,
                                                         jobjectArray extra) {
    (void)cls;
    indoornav_event ev = {.struct_size = sizeof ev};
    int32_t status = indoornav_log_next(PTR(indoornav_log, h), &ev);
    if (!ok(env, status) || status == INDOORNAV_DONE) return 0;
    double v[4] = {ev.t_s, ev.values[0], ev.values[1], ev.values[2]};
    put_d(env, d, v, 4);
    jobject x = NULL;
    if (ev.kind == INDOORNAV_EVENT_WIFI) {
        x = wifi_entries(env, &ev);
        if (x == NULL) return (*env)->ExceptionCheck(env) ? 0 : (out_of_memory(env), 0);
    } else if (ev.kind == INDOORNAV_EVENT_BLE) {
        x = new_string(env, ev.ble_id);
        if (x == NULL) return 0;
    }
    if (x != NULL) (*env)->SetObjectArrayElement(env, extra, 0, x);
    return ev.kind;
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_logRewind(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_log_rewind(PTR(indoornav_log, h)));
}

JNIEXPORT void JNICALL Java_org_indoornav_Native_logFree(JNIEnv *env, jclass cls, jlong h) {
    (void)cls;
    ok(env, indoornav_log_free(PTR(indoornav_log, h)));
}
