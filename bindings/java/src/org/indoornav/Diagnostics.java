package org.indoornav;

/** Counts since the previous {@link Engine#diagnostics()} call, and the state now. */
public final class Diagnostics {
    public static final int START_NONE = 0;
    public static final int START_KNOWN_POSE = 1;
    public static final int START_WIFI = 2;

    public final long accelEvents;
    public final long gyroEvents;
    public final long magEvents;
    public final long wifiEvents;
    public final long pressureEvents;
    public final long bleEvents;
    /** Refused by the library before the engine saw them (not finite, bad entries). */
    public final long refusedEvents;
    /** More than the reorder window late (dropped). */
    public final long lateEvents;
    public final long reorderedEvents;
    public final long overflowEvents;
    public final long steps;
    public final long wifiAttempts;
    public final long wifiUsed;
    public final long mmAttempts;
    public final long mmUsed;
    public final long drOnlySpans;
    public final long recoveries;
    public final long resets;
    public final long outsideMapSteps;
    public final long magSaturated;
    public final long magMissing;
    /** Epochs and fixes dropped because nobody read them. */
    public final long outputDropped;
    /** {@link #START_NONE}, {@link #START_KNOWN_POSE}, {@link #START_WIFI}. */
    public final int startKind;
    /** Conditions seen at any step so far (or-ed). */
    public final int conditionsSeen;
    /** NaN before. */
    public final double alignedAtS;
    /** NaN before. */
    public final double startedAtS;
    /** NaN when none. */
    public final double lastPressureHpa;
    public final double lastSearchRadiusM;
    /** Reason of the newest WiFi attempt, null before the first. */
    public final String wifiLastReason;
    /** Reason of the newest magnetic attempt, null before the first. */
    public final String mmLastReason;

    Diagnostics(long[] c, double[] d, int[] i, String[] r) {
        accelEvents = c[0];
        gyroEvents = c[1];
        magEvents = c[2];
        wifiEvents = c[3];
        pressureEvents = c[4];
        bleEvents = c[5];
        refusedEvents = c[6];
        lateEvents = c[7];
        reorderedEvents = c[8];
        overflowEvents = c[9];
        steps = c[10];
        wifiAttempts = c[11];
        wifiUsed = c[12];
        mmAttempts = c[13];
        mmUsed = c[14];
        drOnlySpans = c[15];
        recoveries = c[16];
        resets = c[17];
        outsideMapSteps = c[18];
        magSaturated = c[19];
        magMissing = c[20];
        outputDropped = c[21];
        startKind = i[0];
        conditionsSeen = i[1];
        alignedAtS = d[0];
        startedAtS = d[1];
        lastPressureHpa = d[2];
        lastSearchRadiusM = d[3];
        wifiLastReason = r[0];
        mmLastReason = r[1];
    }
}
