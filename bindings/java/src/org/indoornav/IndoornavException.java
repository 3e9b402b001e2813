package org.indoornav;

/**
 * A call into the native library failed: {@link #code()} is its status code (one of the constants below, the
 * {@code INDOORNAV_ERR_*} of {@code include/indoornav.h}), the message says what failed and why (for a file,
 * the file, line and field). Unchecked, so Kotlin and lambdas need no ceremony.
 */
public class IndoornavException extends RuntimeException {
    private static final long serialVersionUID = 1L;

    /** A handle is null (the object was closed). */
    public static final int NULL_HANDLE = -1;
    /** A handle that was freed already, never issued, or of another kind. */
    public static final int INVALID_HANDLE = -2;
    /** An argument is wrong: null, not finite, not text, too short. */
    public static final int INVALID_ARGUMENT = -3;
    /** The event came more than the reorder window (1 s) behind newer events: dropped. */
    public static final int OUT_OF_ORDER = -4;
    /** The operating system refused (missing file, permissions). */
    public static final int IO = -5;
    /** A file's content is wrong (not a site map, a malformed log). */
    public static final int FORMAT = -6;
    /** The configuration text is wrong (the message names the key). */
    public static final int CONFIG = -7;
    /** The strategy name is not one of the engine's. */
    public static final int UNKNOWN_STRATEGY = -8;
    /** The data is valid but not enough (no WiFi reference points, no truth for a known start). */
    public static final int INSUFFICIENT_DATA = -9;
    /** The engine was finished: it takes no more events. */
    public static final int FINISHED = -10;
    /** An internal error of the library, caught at the boundary; close the object. */
    public static final int PANIC = -99;

    private final int code;

    public IndoornavException(int code, String message) {
        super(message);
        this.code = code;
    }

    /** The status code. */
    public int code() {
        return code;
    }
}
