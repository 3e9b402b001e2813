package org.indoornav;

/**
 * One walk, one strategy: push the sensor events in time order (one clock, seconds), read the estimate, the
 * epochs and the fixes as they come, {@link #finish()}, {@link #close()}.
 *
 * <p>Every method may be called from any thread; calls on one engine are serialised by the native library.
 * Push methods throw {@link IndoornavException}: {@link IndoornavException#OUT_OF_ORDER} for an event more
 * than the reorder window (1 s) late (it was dropped; catch it if your clocks can jump),
 * {@link IndoornavException#INVALID_ARGUMENT} for a value that is not finite (not pushed),
 * {@link IndoornavException#FINISHED} after {@link #finish()}.
 */
public final class Engine implements AutoCloseable {
    /** Gyro samples from a raw gyroscope (Android {@code TYPE_GYROSCOPE_UNCALIBRATED}). */
    public static final int GYRO_RAW = 0;
    /** Gyro samples the OS calibrated already (Android {@code TYPE_GYROSCOPE}). */
    public static final int GYRO_OS_CALIBRATED = 1;

    private volatile long handle;

    /**
     * @param map the site map, or null for strategies that need none ("dr" from a known start)
     * @param strategy a strategy name ({@link Indoornav#strategies()}), e.g. "dr+wifi+mm@dr+wifi"
     * @param configToml null for the defaults, or TOML text overriding some keys of configs/default.toml
     * @param start the known start pose, or null when none is known (the engine starts itself from WiFi: the
     *     Kalman strategies from a fit of several fixes, "pf" at the first usable scan)
     */
    public Engine(SiteMap map, String strategy, String configToml, StartPose start) {
        handle = Native.engineNew(
                map == null ? 0 : map.handle,
                strategy,
                configToml,
                start == null ? null : start.numbers(),
                start == null ? 0 : start.floor);
    }

    /** What kind of gyro samples come ({@link #GYRO_RAW}, {@link #GYRO_OS_CALIBRATED}); before the first event. */
    public void setGyroPrior(int prior) {
        Native.engineSetGyroPrior(handle, prior);
    }

    /** Accelerometer: specific force, m/s^2, device frame (gravity included). */
    public void pushAccel(double tS, double x, double y, double z) {
        Native.enginePushAccel(handle, tS, x, y, z);
    }

    /** Gyroscope: rad/s, device frame. */
    public void pushGyro(double tS, double x, double y, double z) {
        Native.enginePushGyro(handle, tS, x, y, z);
    }

    /** Magnetometer: microtesla, device frame. */
    public void pushMag(double tS, double x, double y, double z) {
        Native.enginePushMag(handle, tS, x, y, z);
    }

    /** Barometer: hPa. */
    public void pushPressure(double tS, double pressureHpa) {
        Native.enginePushPressure(handle, tS, pressureHpa);
    }

    /**
     * One WiFi scan delivered at {@code tS}: per entry the BSSID, the RSS (dBm) and, optionally (null), the
     * frequency (MHz) and when the AP was last heard (seconds on the events' clock; the engine does not use
     * these two yet).
     */
    public void pushWifi(double tS, String[] bssids, double[] rssDbm, double[] frequencyMhz, double[] entryTimeS) {
        Native.enginePushWifi(handle, tS, bssids, rssDbm, frequencyMhz, entryTimeS);
    }

    /** One BLE advertisement (counted; no strategy positions with BLE yet). */
    public void pushBle(double tS, String beaconId, double rssDbm) {
        Native.enginePushBle(handle, tS, beaconId, rssDbm);
    }

    /** Processes the events the reorder buffer holds (e.g. when the app goes to the background). */
    public void flush() {
        Native.engineFlush(handle);
    }

    /** Ends the walk: the last epochs and fixes become readable; pushes then throw. */
    public void finish() {
        Native.engineFinish(handle);
    }

    /** The current estimate, or null when there is none yet. */
    public Estimate estimate() {
        double[] d = new double[11];
        int[] i = new int[5];
        return Native.engineEstimate(handle, d, i) ? new Estimate(d, i) : null;
    }

    /** The oldest output epoch not read yet, or null. */
    public Epoch nextEpoch() {
        double[] d = new double[7];
        int[] i = new int[2];
        return Native.engineNextEpoch(handle, d, i) ? new Epoch(d, i) : null;
    }

    /** The oldest fix not read yet, or null. */
    public Fix nextFix() {
        double[] d = new double[6];
        int[] i = new int[2];
        String reason = Native.engineNextFix(handle, d, i);
        return reason == null ? null : new Fix(d, i, reason);
    }

    /** Counts since the previous call, and the state now. */
    public Diagnostics diagnostics() {
        long[] c = new long[22];
        double[] d = new double[4];
        int[] i = new int[2];
        String[] r = new String[2];
        Native.engineDiagnostics(handle, c, d, i, r);
        return new Diagnostics(c, d, i, r);
    }

    /** Every diagnostic so far as one JSON object (as the Python API's diagnostics). */
    public String diagnosticsJson() {
        return Native.engineDiagnosticsJson(handle);
    }

    /** Frees the native engine; later calls throw {@link IndoornavException#NULL_HANDLE}. */
    @Override
    public void close() {
        long h = handle;
        handle = 0;
        if (h != 0) {
            Native.engineFree(h);
        }
    }
}
