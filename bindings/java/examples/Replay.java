import java.io.IOException;
import java.io.PrintStream;
import java.io.BufferedOutputStream;
import java.math.BigDecimal;
import java.math.MathContext;
import java.math.RoundingMode;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Paths;

import org.indoornav.Diagnostics;
import org.indoornav.Engine;
import org.indoornav.Epoch;
import org.indoornav.Indoornav;
import org.indoornav.LogStream;
import org.indoornav.SiteMap;
import org.indoornav.StartPose;

/**
 * Replays a recorded log through the Java binding the way an app feeds live sensors, and prints the trajectory
 * as the CSV that {@code indoornav locate SITE.db LOG --strategy STRATEGY --out FILE.csv} writes. The same
 * calls as examples/c/replay.c.
 *
 * <pre>java -Djava.library.path=DIR -cp CLASSES Replay [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]</pre>
 *
 * {@code --init none}, the default as in {@code indoornav locate}, gives the engine no start pose;
 * {@code --init truth} starts from the log's known start.
 */
public final class Replay {
    private static final String COLUMNS = "kind,t_s,unix_time_s,x_m,y_m,floor,heading_rad,cov_ee_m2,cov_en_m2,cov_nn_m2";

    /**
     * A double as Python's repr() writes it: the fewest significant digits that read back to the same value,
     * fixed notation for decimal exponents -4..15, else d.ddde+XX; empty when not finite.
     */
    static String pyRepr(double v) {
        if (Double.isNaN(v) || Double.isInfinite(v)) {
            return "";
        }
        if (v == 0.0) {
            return (1.0 / v < 0) ? "-0.0" : "0.0";
        }
        BigDecimal exact = new BigDecimal(v);
        BigDecimal shortest = exact;
        for (int precision = 1; precision <= 17; precision++) {
            shortest = exact.round(new MathContext(precision, RoundingMode.HALF_EVEN));
            if (shortest.doubleValue() == v) {
                break;
            }
        }
        String digits = shortest.unscaledValue().abs().toString().replaceAll("0+$", "");
        if (digits.isEmpty()) {
            digits = "0";
        }
        // Decimal exponent of the first digit.
        int exponent = shortest.precision() - shortest.scale() - 1;
        StringBuilder b = new StringBuilder(v < 0 ? "-" : "");
        if (exponent >= -4 && exponent < 16) {
            if (exponent >= 0) {
                for (int i = 0; i <= exponent; i++) {
                    b.append(i < digits.length() ? digits.charAt(i) : '0');
                }
                b.append('.');
                b.append(exponent + 1 < digits.length() ? digits.substring(exponent + 1) : "0");
            } else {
                b.append("0.");
                for (int i = 0; i < -exponent - 1; i++) {
                    b.append('0');
                }
                b.append(digits);
            }
        } else {
            b.append(digits.charAt(0));
            if (digits.length() > 1) {
                b.append('.').append(digits, 1, digits.length());
            }
            b.append('e').append(exponent < 0 ? '-' : '+');
            b.append(String.format("%02d", Math.abs(exponent)));
        }
        return b.toString();
    }

    private static void printEpochs(Engine engine, long startUnixNs, PrintStream out) {
        for (Epoch e = engine.nextEpoch(); e != null; e = engine.nextEpoch()) {
            double unixS = startUnixNs != 0 ? (double) startUnixNs * 1e-9 + e.tS : Double.NaN;
            out.println(String.join(",", e.kindName(), pyRepr(e.tS), pyRepr(unixS), pyRepr(e.xM), pyRepr(e.yM),
                    Integer.toString(e.floor), pyRepr(e.headingRad), pyRepr(e.covEeM2), pyRepr(e.covEnM2),
                    pyRepr(e.covNnM2)));
        }
    }

    public static void main(String[] args) throws IOException {
        String usage = "usage: Replay [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]";
        boolean knownStart = false;
        if (args.length > 1 && args[0].equals("--init")) {
            if (!args[1].equals("truth") && !args[1].equals("none")) {
                System.err.println(usage);
                System.exit(2);
            }
            knownStart = args[1].equals("truth");
            args = java.util.Arrays.copyOfRange(args, 2, args.length);
        }
        if (args.length < 3 || args.length > 4) {
            System.err.println(usage);
            System.exit(2);
        }
        if (Indoornav.abiVersion() != Indoornav.ABI_VERSION) {
            System.err.println("Replay: library ABI " + Indoornav.abiVersion() + ", binding ABI " + Indoornav.ABI_VERSION);
            System.exit(2);
        }
        String config = args.length == 4 ? new String(Files.readAllBytes(Paths.get(args[3])), StandardCharsets.UTF_8) : null;
        PrintStream out = new PrintStream(new BufferedOutputStream(System.out, 1 << 16), false, "UTF-8");
        long count = 0;
        try (LogStream log = LogStream.open(args[1], config)) {
            StartPose start = knownStart ? log.startPose() : null;
            Engine engine;
            if (args[0].equals("-")) {
                engine = new Engine(null, args[2], config, start);
            } else {
                // The engine keeps what it needs from the map.
                try (SiteMap map = SiteMap.open(args[0])) {
                    engine = new Engine(map, args[2], config, start);
                }
            }
            try (Engine e = engine) {
                e.setGyroPrior(log.gyroPrior);
                out.println(COLUMNS);
                LogStream.Event ev = new LogStream.Event();
                while (log.next(ev)) {
                    double[] v = ev.values;
                    switch (ev.kind) {
                        case LogStream.GYRO: e.pushGyro(ev.tS, v[0], v[1], v[2]); break;
                        case LogStream.ACCEL: e.pushAccel(ev.tS, v[0], v[1], v[2]); break;
                        case LogStream.MAG: e.pushMag(ev.tS, v[0], v[1], v[2]); break;
                        case LogStream.PRESSURE: e.pushPressure(ev.tS, v[0]); break;
                        case LogStream.WIFI: e.pushWifi(ev.tS, ev.bssids, ev.rssDbm, ev.frequencyMhz, ev.entryTimeS); break;
                        case LogStream.BLE: e.pushBle(ev.tS, ev.bleId, v[0]); break;
                        default: throw new IllegalStateException("unknown event kind " + ev.kind);
                    }
                    // An app reads the output a few times a second, not after every sample.
                    if (++count % 1000 == 0) {
                        printEpochs(e, log.startUnixNs, out);
                    }
                }
                e.finish();
                printEpochs(e, log.startUnixNs, out);
                Diagnostics d = e.diagnostics();
                System.err.printf("Replay: %d events, %d steps, WiFi %d of %d used, magnetic %d of %d used%n", count,
                        d.steps, d.wifiUsed, d.wifiAttempts, d.mmUsed, d.mmAttempts);
            }
        }
        out.flush();
    }
}
