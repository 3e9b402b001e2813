package org.indoornav;

import java.util.ArrayList;
import java.util.List;

/** Versions of the native library and the engine's strategies. */
public final class Indoornav {
    private Indoornav() {}

    /** The interface version these classes were written for ({@code INDOORNAV_ABI_VERSION}). */
    public static final int ABI_VERSION = 1;

    /** The interface version of the loaded library; compare with {@link #ABI_VERSION}. */
    public static int abiVersion() {
        return Native.abiVersion();
    }

    /** The library's version, e.g. "0.1.0". */
    public static String version() {
        return Native.version();
    }

    /** Every strategy name the engine knows, in the thesis's order. */
    public static List<String> strategies() {
        List<String> names = new ArrayList<>();
        for (int i = 0; ; i++) {
            String n = Native.strategyName(i);
            if (n == null) {
                return names;
            }
            names.add(n);
        }
    }
}
