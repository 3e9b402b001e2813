package org.indoornav;

/** A site map ({@code indoornav survey --out SITE.db}). Close it once the engines are made: they keep what they need. */
public final class SiteMap implements AutoCloseable {
    long handle;

    private SiteMap(long handle) {
        this.handle = handle;
    }

    /** Opens a site-map file. */
    public static SiteMap open(String path) {
        return new SiteMap(Native.siteMapOpen(path));
    }

    /** Opens a site map from the bytes of a site-map file (e.g. an app asset), without a temporary file. */
    public static SiteMap fromBytes(byte[] bytes) {
        return new SiteMap(Native.siteMapOpenBytes(bytes));
    }

    /** The site's name. */
    public String name() {
        return Native.siteMapInfo(handle, new long[4]);
    }

    /** Counts: floors, access points, WiFi reference points, magnetic reference points. */
    public long[] counts() {
        long[] c = new long[4];
        Native.siteMapInfo(handle, c);
        return c;
    }

    @Override
    public void close() {
        long h = handle;
        handle = 0;
        if (h != 0) {
            Native.siteMapFree(h);
        }
    }
}
