// Decode every message of an MCAP file with Foxglove's readers: @mcap/core's indexed reader,
// @mcap/support's decompression handlers and protobuf descriptors (protobufjs), JSON as text.
// Prints one JSON line per message {topic, log_time_ns, data} with google.protobuf.Timestamp
// written as {sec, nsec} (Foxglove's JSON time), then a last line {"summary": {...}}.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";

const path = process.argv[2];
const fh = await open(path, "r");
const size = (await fh.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await fh.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });

function plain(v) {
  if (Array.isArray(v)) return v.map(plain);
  if (v !== null && typeof v === "object") {
    const keys = Object.keys(v);
    if (keys.length === 2 && "seconds" in v && "nanos" in v) return { sec: Number(v.seconds), nsec: v.nanos };
    const out = {};
    for (const k of keys) out[k] = plain(v[k]);
    return out;
  }
  return v;
}

const decoders = new Map();
const text = new TextDecoder();
for (const [id, ch] of reader.channelsById) {
  const schema = reader.schemasById.get(ch.schemaId);
  if (ch.messageEncoding === "protobuf") {
    const type = protobufFromBinaryDescriptor(schema.data).lookupType(schema.name);
    decoders.set(id, (data) => plain(type.toObject(type.decode(data), { longs: Number, enums: Number, defaults: true })));
  } else if (ch.messageEncoding === "json") {
    decoders.set(id, (data) => JSON.parse(text.decode(data)));
  } else {
    throw new Error(`no decoder for ${ch.messageEncoding}`);
  }
}
let n = 0;
const lines = [];
for await (const m of reader.readMessages()) {
  const ch = reader.channelsById.get(m.channelId);
  lines.push(JSON.stringify({ topic: ch.topic, log_time_ns: Number(m.logTime), data: decoders.get(m.channelId)(m.data) }));
  n += 1;
  if (lines.length >= 1000) { process.stdout.write(lines.join("\n") + "\n"); lines.length = 0; }
}
if (lines.length) process.stdout.write(lines.join("\n") + "\n");
const st = reader.statistics;
process.stdout.write(JSON.stringify({ summary: { messages: n, message_count: Number(st.messageCount), chunks: reader.chunkIndexes.length } }) + "\n");
await fh.close();
