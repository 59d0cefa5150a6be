// Decode what a live Foxglove WebSocket session received, with the parsers Foxglove uses.
//   node decode-live.mjs <session.json>
// Input: {"channels": {topic: {schemaName, schemaEncoding, schema, encoding}},
//         "messages": [{topic, data (base64)}]}.
// Prints JSON: {"channels": {topic: {schemaName, fields, messages, decoded, last}}, "errors": [...]}.
// "last" is the last decoded message (bigints as strings). Exit 1 on any failure.
import { readFile } from "node:fs/promises";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const path = process.argv[2];
if (!path) {
  console.error("usage: node decode-live.mjs <session.json>");
  process.exit(2);
}
const session = JSON.parse(await readFile(path, "utf8"));
const out = { channels: {}, errors: [] };
const readers = new Map();
for (const [topic, ch] of Object.entries(session.channels)) {
  const entry = { schemaName: ch.schemaName, encoding: ch.encoding, fields: null, messages: 0, decoded: 0 };
  out.channels[topic] = entry;
  if (ch.encoding !== "cdr" || ch.schemaEncoding !== "ros2msg" || !ch.schema) {
    out.errors.push(`${topic}: not a cdr channel with a ros2msg schema`);
    continue;
  }
  try {
    const defs = parse(ch.schema, { ros2: true });
    entry.fields = defs[0].definitions.map((d) => d.name);
    readers.set(topic, new MessageReader(defs));
  } catch (err) {
    out.errors.push(`${topic}: schema does not parse: ${err.message}`);
  }
}
const plain = (v) => JSON.parse(JSON.stringify(v, (_k, x) => (typeof x === "bigint" ? x.toString() : ArrayBuffer.isView(x) ? Array.from(x) : x)));
for (const m of session.messages) {
  const entry = out.channels[m.topic];
  if (!entry) continue;
  entry.messages += 1;
  const r = readers.get(m.topic);
  if (!r) continue;
  try {
    const msg = r.readMessage(Buffer.from(m.data, "base64"));
    entry.decoded += 1;
    entry.last = plain(msg);
  } catch (err) {
    if (out.errors.length < 20) out.errors.push(`${m.topic}: ${err.message}`);
  }
}
console.log(JSON.stringify(out, null, 1));
const bad = Object.values(out.channels).some((c) => c.decoded !== c.messages);
process.exit(out.errors.length || bad ? 1 : 0);
