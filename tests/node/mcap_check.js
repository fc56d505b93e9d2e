// Reads MCAP files with Foxglove's own libraries, the way Foxglove Studio opens a file: the
// indexed reader (footer, summary, chunk indexes), zstd/lz4 from @mcap/support, and every message
// decoded by its channel's schema with @foxglove/omgidl-serialization.
//
//   node mcap_check.js FILE.mcap...
//
// Prints one JSON object per file on stdout: {file, profile, library, chunks, messages,
// channels: {topic: {schema, encoding, count, first, last}}} where `first`/`last` are decoded
// messages with long arrays summarised as {size, sum}. Exits 1 (message on stderr) when a file
// does not read or a message does not decode.
"use strict";
const fs = require("fs/promises");
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers } = require("@mcap/support");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");

function summarise(value) {
  if (ArrayBuffer.isView(value)) {
    if (value.length <= 16) return Array.from(value, (v) => (typeof v === "bigint" ? Number(v) : v));
    let sum = 0;
    for (let i = 0; i < value.length; ++i) sum += Number(value[i]);
    return { size: value.length, sum };
  }
  if (Array.isArray(value)) {
    if (value.length <= 16) return value.map(summarise);
    return { size: value.length };
  }
  if (typeof value === "bigint") return Number(value);
  if (value && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = summarise(v);
    return out;
  }
  return value;
}

async function check(file, decompressHandlers) {
  const handle = await fs.open(file, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    const decoders = new Map();
    const channels = {};
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (!schema) throw new Error(`${file}: channel ${channel.topic} has no schema`);
      if (schema.encoding !== "omgidl" || channel.messageEncoding !== "cdr")
        throw new Error(`${file}: channel ${channel.topic}: ${schema.encoding}/${channel.messageEncoding}, expected omgidl/cdr`);
      const text = new TextDecoder().decode(schema.data);
      decoders.set(id, new MessageReader(schema.name, parseIDL(text)));
      channels[channel.topic] = {
        schema: schema.name, encoding: channel.messageEncoding, metadata: Object.fromEntries(channel.metadata),
        count: 0, first: null, last: null, sequences: [],
      };
    }
    let messages = 0;
    let lastTime = -1n;
    for await (const m of reader.readMessages()) {
      if (m.logTime < lastTime) throw new Error(`${file}: messages not in log-time order`);
      lastTime = m.logTime;
      const channel = reader.channelsById.get(m.channelId);
      let decoded;
      try {
        decoded = decoders.get(m.channelId).readMessage(m.data);
      } catch (e) {
        throw new Error(`${file}: ${channel.topic} message ${m.sequence} does not decode: ${e.message}`);
      }
      const c = channels[channel.topic];
      const s = summarise(decoded);
      if (c.count === 0) c.first = s;
      c.last = s;
      ++c.count;
      c.sequences.push(m.sequence);
      ++messages;
    }
    return {
      file, profile: reader.header.profile, library: reader.header.library,
      chunks: reader.chunkIndexes.length, messages,
      statistics_messages: reader.statistics ? Number(reader.statistics.messageCount) : null,
      channels,
    };
  } finally {
    await handle.close();
  }
}

(async () => {
  const decompressHandlers = await loadDecompressHandlers();
  for (const file of process.argv.slice(2)) {
    console.log(JSON.stringify(await check(file, decompressHandlers)));
  }
})().catch((e) => {
  console.error(e.message);
  process.exit(1);
});
