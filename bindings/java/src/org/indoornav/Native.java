package org.indoornav;

/**
 * The JNI entry points (bindings/java/jni/indoornav_jni.c, a thin layer over the C interface). Loads
 * {@code libindoornav_ffi} and {@code libindoornav_jni}: from the absolute paths in the system properties
 * {@code indoornav.ffi.path} and {@code indoornav.jni.path} when set, else by name from
 * {@code java.library.path} (on Android: the app's native library folder). Every native throws
 * {@link IndoornavException} on a negative status.
 */
final class Native {
    private Native() {}

    static {
        load("indoornav.ffi.path", "indoornav_ffi");
        load("indoornav.jni.path", "indoornav_jni");
    }

    private static void load(String property, String name) {
        String path = System.getProperty(property);
        if (path != null && !path.isEmpty()) {
            System.load(path);
        } else {
            System.loadLibrary(name);
        }
    }

    static native int abiVersion();

    static native String version();

    static native String strategyName(int index);

    static native long siteMapOpen(String path);

    static native long siteMapOpenBytes(byte[] bytes);

    /** counts: floors, APs, WiFi RPs, magnetic RPs; returns the site name. */
    static native String siteMapInfo(long map, long[] counts);

    static native void siteMapFree(long map);

    /** pose: null, or t_s, x_m, y_m, heading_rad, position_sigma_m, heading_sigma_rad (NaN: default). */
    static native long engineNew(long map, String strategy, String configToml, double[] pose, int floor);

    static native void engineFree(long engine);

    static native void engineSetGyroPrior(long engine, int prior);

    static native void enginePushAccel(long engine, double tS, double x, double y, double z);

    static native void enginePushGyro(long engine, double tS, double x, double y, double z);

    static native void enginePushMag(long engine, double tS, double x, double y, double z);

    static native void enginePushPressure(long engine, double tS, double pressureHpa);

    static native void enginePushWifi(
            long engine, double tS, String[] bssids, double[] rssDbm, double[] frequencyMhz, double[] entryTimeS);

    static native void enginePushBle(long engine, double tS, String beaconId, double rssDbm);

    static native void engineFlush(long engine);

    static native void engineFinish(long engine);

    /** d: 11 numbers of the estimate, i: mode, floor, kind, conditions, sources; false when there is none. */
    static native boolean engineEstimate(long engine, double[] d, int[] i);

    /** d: t, x, y, heading, cov ee, en, nn; i: kind, floor; false when none is waiting. */
    static native boolean engineNextEpoch(long engine, double[] d, int[] i);

    /** d: t, x, y, sigma, innovation, cost; i: source, used; returns the reason, null when none is waiting. */
    static native String engineNextFix(long engine, double[] d, int[] i);

    /** counts: 22 counts; d: aligned, started, pressure, search radius; i: start kind, conditions seen;
     * reasons: WiFi, magnetic (null before the first). */
    static native void engineDiagnostics(long engine, long[] counts, double[] d, int[] i, String[] reasons);

    static native String engineDiagnosticsJson(long engine);

    static native long logOpen(String path, String configToml);

    /** l: start Unix ns, events, truth points; d: duration; i: gyro prior; s: device, format. */
    static native void logInfo(long log, long[] l, double[] d, int[] i, String[] s);

    /** d: t, x, y, heading, position sigma, heading sigma; i: floor. */
    static native void logStartPose(long log, double[] d, int[] i);

    /** The next event's kind (0 at the end); d: t and values; extra[0]: a WiFi scan's entries as
     * {String[], double[] rss, double[] frequency, double[] time} or a BLE beacon id, else null. */
    static native int logNext(long log, double[] d, Object[] extra);

    static native void logRewind(long log);

    static native void logFree(long log);
}
