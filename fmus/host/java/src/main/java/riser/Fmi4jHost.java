package riser;

import java.io.File;
import java.io.IOException;
import java.io.PrintWriter;
import java.nio.file.Files;
import java.util.ArrayList;
import java.util.List;

import no.ntnu.ihb.fmi4j.importer.fmi2.CoSimulationSlave;
import no.ntnu.ihb.fmi4j.importer.fmi2.Fmu;

/**
 * Runs one FMI 2.0 co-simulation FMU in FMI4j with a fixed communication step.
 *
 * <pre>
 * java -cp target/classes:$(cat target/classpath.txt) riser.Fmi4jHost \
 *     FMU STOP STEP OUTPUT_VRS OUT.csv [INPUTS.csv]
 * </pre>
 *
 * OUTPUT_VRS is a comma-separated list of value references of Real variables to
 * record. INPUTS.csv (optional) has the header "time,VR,VR,..." (value references);
 * before the step from t_k = k STEP the row k is applied (the C host's sample and
 * hold on the same grid). OUT.csv gets "time,VR,..." and one row after
 * initialisation and after every step, each value printed exactly
 * (Double.toString round-trips). Exit status 0 on success, 1 on any FMI error.
 */
public final class Fmi4jHost {
    private Fmi4jHost() {
    }

    private static long[] references(String text) {
        String[] parts = text.split(",");
        long[] vrs = new long[parts.length];
        for (int i = 0; i < parts.length; i++) {
            vrs[i] = Long.parseLong(parts[i].trim());
        }
        return vrs;
    }

    private static void check(boolean ok, String call) {
        if (!ok) {
            throw new IllegalStateException(call + " failed");
        }
    }

    public static void main(String[] args) throws IOException {
        if (args.length < 5) {
            System.err.println("usage: Fmi4jHost FMU STOP STEP OUTPUT_VRS OUT.csv [INPUTS.csv]");
            System.exit(2);
        }
        File fmuFile = new File(args[0]);
        double stop = Double.parseDouble(args[1]);
        double step = Double.parseDouble(args[2]);
        long[] outputs = references(args[3]);
        long[] inputs = new long[0];
        List<double[]> table = new ArrayList<>();
        if (args.length > 5) {
            List<String> lines = Files.readAllLines(new File(args[5]).toPath());
            String header = lines.get(0);
            inputs = references(header.substring(header.indexOf(',') + 1));
            for (String line : lines.subList(1, lines.size())) {
                if (line.isBlank()) {
                    continue;
                }
                String[] cells = line.split(",");
                double[] row = new double[cells.length - 1];
                for (int i = 1; i < cells.length; i++) {
                    row[i - 1] = Double.parseDouble(cells[i]);
                }
                table.add(row);
            }
        }
        long steps = Math.round((stop - 0.0) / step);
        int status = 0;
        try (Fmu fmu = Fmu.from(fmuFile);
             PrintWriter out = new PrintWriter(args[4])) {
            CoSimulationSlave slave = fmu.asCoSimulationFmu().newInstance();
            try {
                check(slave.setupExperiment(0.0, stop, 0.0), "setupExperiment");
                if (!table.isEmpty()) {
                    slave.writeReal(inputs, table.get(0));
                }
                check(slave.enterInitializationMode(), "enterInitializationMode");
                check(slave.exitInitializationMode(), "exitInitializationMode");
                StringBuilder header = new StringBuilder("time");
                for (long vr : outputs) {
                    header.append(',').append(vr);
                }
                out.println(header);
                double[] values = new double[outputs.length];
                write(out, 0.0, slave, outputs, values);
                for (long k = 0; k < steps; k++) {
                    double t = k * step;
                    if (!table.isEmpty()) {
                        slave.writeReal(inputs, table.get((int) Math.min(k, table.size() - 1)));
                    }
                    check(slave.doStep(t, step), "doStep at t = " + t);
                    write(out, (k + 1) * step, slave, outputs, values);
                }
                slave.terminate();
            } catch (IllegalStateException error) {
                System.err.println("Fmi4jHost: " + error.getMessage() + " (" + slave.getLastStatus() + ")");
                status = 1;
            } finally {
                slave.close();
            }
        }
        System.exit(status);
    }

    private static void write(PrintWriter out, double time, CoSimulationSlave slave, long[] outputs,
                              double[] values) {
        slave.readReal(outputs, values);
        StringBuilder row = new StringBuilder(Double.toString(time));
        for (double v : values) {
            row.append(',').append(Double.toString(v));
        }
        out.println(row);
    }
}
