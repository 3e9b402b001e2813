package org.indoornav;

/** The current estimate with its uncertainty and why it is what it is. */
public final class Estimate {
    public static final int MODE_NO_ESTIMATE = 0;
    public static final int MODE_FIXES_ONLY = 1;
    public static final int MODE_TRACKING = 2;
    public static final int MODE_DEAD_RECKONING = 3;
    /** The inertial sensors stopped; WiFi fixes alone move the estimate. */
    public static final int MODE_WIFI_ONLY = 4;
    /** The inertial sensors stopped and nothing else moves the estimate: the position is held. */
    public static final int MODE_HOLDING = 5;

    public static final int CONDITION_NOT_ALIGNED = 1;
    public static final int CONDITION_NOT_STARTED = 2;
    public static final int CONDITION_NO_WIFI_SCANS = 4;
    public static final int CONDITION_WIFI_REJECTED = 8;
    public static final int CONDITION_MAG_SATURATED = 16;
    public static final int CONDITION_MAG_MISSING = 32;
    public static final int CONDITION_MM_REJECTED = 64;
    public static final int CONDITION_OUTSIDE_MAP = 128;
    public static final int CONDITION_INERTIAL_STALE = 256;
    public static final int CONDITION_SENSOR_GAP = 512;

    public static final int SOURCE_WIFI = 1;
    public static final int SOURCE_MM = 2;

    /** One of the {@code MODE_*} values. */
    public final int mode;
    /** Time of the state (the last step or fix), seconds. */
    public final double tS;
    public final double xM;
    public final double yM;
    public final int floor;
    public final double headingRad;
    public final double covEeM2;
    public final double covEnM2;
    public final double covNnM2;
    /** What made the state ({@link Epoch#kind}). */
    public final int kind;
    /** Bit set of {@code CONDITION_*} that hold now. */
    public final int conditions;
    /** Bit set of {@code SOURCE_*} used within {@code fusion.dr_only_after_s}. */
    public final int sourcesUsed;
    /** Time of the newest processed event, seconds. */
    public final double nowS;
    /** Seconds since a fix was last used (infinite when none was). */
    public final double sinceFixS;
    /** Time of the newest used WiFi fix (NaN when none). */
    public final double wifiLastUsedS;
    /** Time of the newest used magnetic fix (NaN when none). */
    public final double mmLastUsedS;

    Estimate(double[] d, int[] i) {
        mode = i[0];
        floor = i[1];
        kind = i[2];
        conditions = i[3];
        sourcesUsed = i[4];
        tS = d[0];
        xM = d[1];
        yM = d[2];
        headingRad = d[3];
        covEeM2 = d[4];
        covEnM2 = d[5];
        covNnM2 = d[6];
        nowS = d[7];
        sinceFixS = d[8];
        wifiLastUsedS = d[9];
        mmLastUsedS = d[10];
    }
}
