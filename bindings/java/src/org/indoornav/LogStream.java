package org.indoornav;

/**
 * A recorded log (IPIN, Microsoft ILC 2.0, canonical) as the stream of events an app would push, in the order
 * the batch replay pushes them; for replays and tests.
 */
public final class LogStream implements AutoCloseable {
    /** Event kinds ({@link Event#kind}). */
    public static final int GYRO = 1;
    public static final int ACCEL = 2;
    public static final int MAG = 3;
    public static final int WIFI = 4;
    public static final int PRESSURE = 5;
    public static final int BLE = 6;

    /** One event; {@link LogStream#next(Event)} fills it in place. */
    public static final class Event {
        public int kind;
        public double tS;
        /** x, y, z of a vector sample; the pressure (hPa) or a BLE RSS (dBm) in values[0]. */
        public final double[] values = new double[3];
        /** A WiFi scan's entries. */
        public String[] bssids;
        public double[] rssDbm;
        public double[] frequencyMhz;
        public double[] entryTimeS;
        /** A BLE event's beacon. */
        public String bleId;

        private final double[] raw = new double[4];
        private final Object[] extra = new Object[1];
    }

    private volatile long handle;
    public final long startUnixNs;
    public final long eventCount;
    public final long truthPoints;
    public final double durationS;
    /** The gyro kind to give the engine ({@link Engine#setGyroPrior}). */
    public final int gyroPrior;
    public final String device;
    public final String format;

    private LogStream(long handle) {
        this.handle = handle;
        long[] l = new long[3];
        double[] d = new double[1];
        int[] i = new int[1];
        String[] s = new String[2];
        Native.logInfo(handle, l, d, i, s);
        startUnixNs = l[0];
        eventCount = l[1];
        truthPoints = l[2];
        durationS = d[0];
        gyroPrior = i[0];
        device = s[0];
        format = s[1];
    }

    /** Opens a log; {@code configToml} (null: defaults) sets the reader and the known start's parameters. */
    public static LogStream open(String path, String configToml) {
        return new LogStream(Native.logOpen(path, configToml));
    }

    /** The known start of {@code indoornav locate --init truth}. */
    public StartPose startPose() {
        double[] d = new double[6];
        int[] i = new int[1];
        Native.logStartPose(handle, d, i);
        return new StartPose(d[0], d[1], d[2], d[3], i[0], d[4], d[5]);
    }

    /** Fills {@code ev} with the next event; false at the end. */
    public boolean next(Event ev) {
        ev.extra[0] = null;
        int kind = Native.logNext(handle, ev.raw, ev.extra);
        if (kind == 0) {
            return false;
        }
        ev.kind = kind;
        ev.tS = ev.raw[0];
        ev.values[0] = ev.raw[1];
        ev.values[1] = ev.raw[2];
        ev.values[2] = ev.raw[3];
        ev.bleId = null;
        if (kind == WIFI) {
            Object[] w = (Object[]) ev.extra[0];
            ev.bssids = (String[]) w[0];
            ev.rssDbm = (double[]) w[1];
            ev.frequencyMhz = (double[]) w[2];
            ev.entryTimeS = (double[]) w[3];
        } else if (kind == BLE) {
            ev.bleId = (String) ev.extra[0];
        }
        return true;
    }

    /** Back to the first event. */
    public void rewind() {
        Native.logRewind(handle);
    }

    @Override
    public void close() {
        long h = handle;
        handle = 0;
        if (h != 0) {
            Native.logFree(h);
        }
    }
}
