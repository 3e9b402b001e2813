package org.indoornav;

/** A position fix offered to the strategy and what happened to it. */
public final class Fix {
    public static final int WIFI = 0;
    public static final int WIFI_DIFF = 1;
    public static final int WIFI_PROFILE = 2;
    public static final int WIFI_TRILAT = 3;
    public static final int MM = 4;
    public static final int KNOWN = 5;

    /** {@link #WIFI}, ..., {@link #MM}. */
    public final int source;
    /** Whether it changed the estimate. */
    public final boolean used;
    /** Why it was used or refused: a stable code ("used", "innovation_above_gate", "too_few_aps", ...). */
    public final String reason;
    public final double tS;
    /** NaN when the attempt got no position. */
    public final double xM;
    public final double yM;
    public final double sigmaM;
    public final double innovationM;
    public final double cost;

    Fix(double[] d, int[] i, String reason) {
        source = i[0];
        used = i[1] != 0;
        this.reason = reason;
        tS = d[0];
        xM = d[1];
        yM = d[2];
        sigmaM = d[3];
        innovationM = d[4];
        cost = d[5];
    }
}
