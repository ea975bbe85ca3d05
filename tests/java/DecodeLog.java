// Decodes every event of an LCM log with the generated Java classes of the
// DiRAC types (dirac_types.jar), the class picked by the message's 8-byte
// fingerprint, and prints one JSON object per event: channel, type, fields.
// Used by tests/test_spy.py: args = log file, dirac_types.jar.
import java.io.ByteArrayInputStream;
import java.io.DataInputStream;
import java.io.EOFException;
import java.io.FileDescriptor;
import java.io.FileOutputStream;
import java.io.PrintStream;
import java.lang.reflect.Array;
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.util.Enumeration;
import java.util.HashMap;
import java.util.Map;
import java.util.jar.JarEntry;
import java.util.jar.JarFile;

import lcm.logging.Log;

public class DecodeLog {
    public static void main(String[] args) throws Exception {
        Map<Long, Class<?>> byFingerprint = classes(args[1]);
        PrintStream out = new PrintStream(new FileOutputStream(FileDescriptor.out), true, "UTF-8");
        Log log = new Log(args[0], "r");
        while (true) {
            Log.Event ev;
            try {
                ev = log.readNext();
            } catch (EOFException end) {
                break;
            }
            Class<?> c = null;
            if (ev.data.length >= 8)
                c = byFingerprint.get(new DataInputStream(new ByteArrayInputStream(ev.data)).readLong());
            String head = "{\"channel\":" + str(ev.channel) + ",\"type\":";
            if (c == null) {
                out.println(head + "null}");
                continue;
            }
            Object msg = c.getConstructor(byte[].class).newInstance((Object) ev.data);
            out.println(head + str(c.getSimpleName()) + ",\"fields\":" + json(msg) + "}");
        }
        log.close();
    }

    static Map<Long, Class<?>> classes(String jarPath) throws Exception {
        Map<Long, Class<?>> map = new HashMap<>();
        try (JarFile jar = new JarFile(jarPath)) {
            for (Enumeration<JarEntry> e = jar.entries(); e.hasMoreElements();) {
                String name = e.nextElement().getName();
                if (!name.endsWith(".class")) continue;
                Class<?> c = Class.forName(name.substring(0, name.length() - 6).replace('/', '.'));
                try {
                    map.put(c.getField("LCM_FINGERPRINT").getLong(null), c);
                } catch (NoSuchFieldException notAType) {
                }
            }
        }
        return map;
    }

    static String json(Object v) throws IllegalAccessException {
        if (v == null) return "null";
        Class<?> c = v.getClass();
        if (c.isArray()) {
            StringBuilder b = new StringBuilder("[");
            for (int i = 0; i < Array.getLength(v); i++) b.append(i > 0 ? "," : "").append(json(Array.get(v, i)));
            return b.append(']').toString();
        }
        if (v instanceof String) return str((String) v);
        if (v instanceof Float) return Double.toString(((Float) v).doubleValue()); // exact, as Python reads a float32
        if (v instanceof Number || v instanceof Boolean) return v.toString();
        StringBuilder b = new StringBuilder("{");
        for (Field f : c.getFields()) {
            if (Modifier.isStatic(f.getModifiers())) continue;
            b.append(b.length() > 1 ? "," : "").append(str(f.getName())).append(':').append(json(f.get(v)));
        }
        return b.append('}').toString();
    }

    static String str(String s) {
        StringBuilder b = new StringBuilder("\"");
        for (char ch : s.toCharArray()) {
            if (ch == '"' || ch == '\\') b.append('\\').append(ch);
            else if (ch < 0x20) b.append(String.format("\\u%04x", (int) ch));
            else b.append(ch);
        }
        return b.append('"').toString();
    }
}
