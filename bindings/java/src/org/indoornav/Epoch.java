package org.indoornav;

/** One output epoch: a row of the trajectory (one per step and per used fix for the filter strategies). */
public final class Epoch {
    public static final int START = 0;
    public static final int STEP = 1;
    public static final int WIFI = 2;
    public static final int MM = 3;

    /** What made it: {@link #START}, {@link #STEP}, {@link #WIFI}, {@link #MM}. */
    public final int kind;
    public final double tS;
    public final double xM;
    public final double yM;
    public final int floor;
    /** NaN when the strategy has no heading. */
    public final double headingRad;
    public final double covEeM2;
    public final double covEnM2;
    public final double covNnM2;

    Epoch(double[] d, int[] i) {
        kind = i[0];
        floor = i[1];
        tS = d[0];
        xM = d[1];
        yM = d[2];
        headingRad = d[3];
        covEeM2 = d[4];
        covEnM2 = d[5];
        covNnM2 = d[6];
    }

    /** The stable name of the kind, as in the trajectory CSV. */
    public String kindName() {
        switch (kind) {
            case START: return "start";
            case STEP: return "step";
            case WIFI: return "wifi";
            case MM: return "mm";
            default: return "";
        }
    }
}
