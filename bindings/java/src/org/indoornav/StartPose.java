package org.indoornav;

/** A known start: where the walker is at {@code tS} and where it walks (site frame, heading clockwise from north). */
public final class StartPose {
    public final double tS;
    public final double xM;
    public final double yM;
    public final double headingRad;
    public final int floor;
    /** Position standard deviation per axis, metres; NaN for the configured default. */
    public final double positionSigmaM;
    /** Heading standard deviation, radians; NaN for the configured default. */
    public final double headingSigmaRad;

    public StartPose(double tS, double xM, double yM, double headingRad, int floor) {
        this(tS, xM, yM, headingRad, floor, Double.NaN, Double.NaN);
    }

    public StartPose(
            double tS, double xM, double yM, double headingRad, int floor, double positionSigmaM, double headingSigmaRad) {
        this.tS = tS;
        this.xM = xM;
        this.yM = yM;
        this.headingRad = headingRad;
        this.floor = floor;
        this.positionSigmaM = positionSigmaM;
        this.headingSigmaRad = headingSigmaRad;
    }

    double[] numbers() {
        return new double[] {tS, xM, yM, headingRad, positionSigmaM, headingSigmaRad};
    }
}
