// Runs Foxglove Studio's own JSON Schema loader (parseJsonSchema, MPL-2.0, as
// shipped in the pinned @foxglove/studio-base bundle) on channels given as JSON
// on stdin: [{"topic", "schemaName", "schema" (text), "messages": [text, ...]}].
// Prints one JSON line per channel: {"topic", "ok", "error", "messages": [parsed]},
// the messages deserialized the way Studio does (JSON.parse, then the schema's
// postprocessing). Exits 2 when the loader cannot be found in the bundle.
"use strict";
const fs = require("fs");

/** Foxglove's parseJsonSchema, cut out of the studio-base bundle and compiled. */
function loadParseJsonSchema() {
  const bundlePath = require.resolve("@foxglove/studio-base/assets/index.js");
  const bundle = fs.readFileSync(bundlePath, "utf8");
  const head = "function parseJsonSchema(rootJsonSchema, rootTypeName) {";
  const tail = "    return { datatypes, postprocessValue };\n}";
  const start = bundle.indexOf(head);
  const end = start < 0 ? -1 : bundle.indexOf(tail, start);
  if (start < 0 || end < 0) {
    console.error(`error: no parseJsonSchema in ${bundlePath}`);
    process.exit(2);
  }
  const source = bundle.slice(start, end + tail.length);
  // The loader's one dependency, @protobufjs/base64, for base64 `bytes` fields.
  const base64 = {
    length: (s) => Buffer.from(s, "base64").length,
    decode: (s, out, offset) => {
      const bytes = Buffer.from(s, "base64");
      out.set(bytes, offset);
      return bytes.length;
    },
  };
  return new Function("base64", `${source}\nreturn parseJsonSchema;`)(base64);
}

const parseJsonSchema = loadParseJsonSchema();
const channels = JSON.parse(fs.readFileSync(0, "utf8"));
for (const c of channels) {
  const out = { topic: c.topic, ok: true, error: null, messages: [] };
  try {
    const schema = JSON.parse(c.schema);
    if (typeof schema !== "object") {
      throw new Error(`Invalid schema, expected JSON object, got ${typeof schema}`);
    }
    const { postprocessValue } = parseJsonSchema(schema, c.schemaName);
    out.messages = (c.messages ?? []).map((m) => postprocessValue(JSON.parse(m)));
  } catch (e) {
    out.ok = false;
    out.error = String(e.message ?? e);
  }
  console.log(JSON.stringify(out));
}
