// Decode every message of every channel of an MCAP file with the parsers Foxglove uses.
//   node decode.mjs <file.mcap>
// Prints JSON: {"profile", "channels": {topic: {schema, encoding, messages, decoded}}, "errors": [...]}.
// Exit 1 if any message fails to decode or a channel has no ros2msg schema.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const path = process.argv[2];
if (!path) {
  console.error("usage: node decode.mjs <file.mcap>");
  process.exit(2);
}
const handle = await open(path, "r");
const reader = await McapIndexedReader.Initialize({
  readable: new FileHandleReadable(handle),
  decompressHandlers: await loadDecompressHandlers(),
});
const out = { profile: reader.header.profile, library: reader.header.library, channels: {}, errors: [] };
const readers = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  const entry = { schema: schema?.name ?? null, encoding: schema?.encoding ?? null, messageEncoding: channel.messageEncoding, qos: channel.metadata.get("offered_qos_profiles") ?? null, messages: 0, decoded: 0 };
  out.channels[channel.topic] = entry;
  if (!schema || schema.encoding !== "ros2msg" || schema.data.byteLength === 0) {
    out.errors.push(`${channel.topic}: no ros2msg schema`);
    continue;
  }
  const text = new TextDecoder().decode(schema.data);
  readers.set(id, new MessageReader(parse(text, { ros2: true })));
}
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const entry = out.channels[channel.topic];
  entry.messages += 1;
  const r = readers.get(message.channelId);
  if (!r) continue;
  try {
    const msg = r.readMessage(message.data);
    if (msg === undefined || msg === null) throw new Error("empty decode");
    entry.decoded += 1;
    if (!entry.sample) entry.sample = Object.keys(msg);
  } catch (err) {
    if (out.errors.length < 20) out.errors.push(`${channel.topic} @ ${message.logTime}: ${err.message}`);
  }
}
await handle.close();
console.log(JSON.stringify(out, null, 1));
const bad = Object.values(out.channels).some((c) => c.decoded !== c.messages);
process.exit(out.errors.length || bad ? 1 : 0);
