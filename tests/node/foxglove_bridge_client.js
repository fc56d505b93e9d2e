// Foxglove's own WebSocket client (@foxglove/ws-protocol over `ws`) against a fovea Foxglove
// server: connects, lists the channels, subscribes, and decodes every message it receives with
// Foxglove's OMG IDL deserialiser and the schema its channel advertised. Prints one JSON object
// (the report the C++ tests check) on stdout.
//
//   node foxglove_bridge_client.js --url ws://127.0.0.1:8765 [--topics a,b | --all]
//        [--seconds 3] [--clients 1] [--stall-after 1] [--wait-topics a,b] [--probe-errors]
//
// --wait-topics: wait (up to --wait-seconds) until these topics are advertised before
//   subscribing; --stall-after N: after N messages the client stops reading its socket for the
//   rest of --seconds, then reads again for --drain-seconds; --probe-errors: first sends
//   requests the server must refuse with a status message and not a disconnect.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");
const WebSocket = require("ws");

function parseArgs(argv) {
  const args = { seconds: 3, clients: 1, waitSeconds: 20, drainSeconds: 2, topics: [], all: false };
  for (let i = 2; i < argv.length; ++i) {
    const a = argv[i];
    const next = () => argv[++i];
    if (a === "--url") args.url = next();
    else if (a === "--topics") args.topics = next().split(",").filter(Boolean);
    else if (a === "--all") args.all = true;
    else if (a === "--seconds") args.seconds = Number(next());
    else if (a === "--clients") args.clients = Number(next());
    else if (a === "--stall-after") args.stallAfter = Number(next());
    else if (a === "--drain-seconds") args.drainSeconds = Number(next());
    else if (a === "--wait-topics") args.waitTopics = next().split(",").filter(Boolean);
    else if (a === "--wait-seconds") args.waitSeconds = Number(next());
    else if (a === "--probe-errors") args.probeErrors = true;
    else throw new Error(`unknown argument ${a}`);
  }
  if (!args.url) throw new Error("--url is required");
  return args;
}

// A decoded message made small enough to print: long arrays become {length, mean}.
function summarise(value) {
  if (ArrayBuffer.isView(value) || Array.isArray(value)) {
    if (value.length > 64) {
      let sum = 0;
      for (let i = 0; i < value.length; ++i) sum += Number(value[i]);
      return { length: value.length, mean: value.length ? sum / value.length : 0 };
    }
    return Array.from(value, summarise);
  }
  if (typeof value === "bigint") return Number(value);
  if (value && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = summarise(v);
    return out;
  }
  return value;
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function runClient(args, index) {
  const ws = new WebSocket(args.url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  const report = {
    index, serverInfo: null, channels: {}, statuses: [], errors: [], received: {}, closed: false,
  };
  const channels = new Map();  // id -> {topic, reader}
  const subs = new Map();      // subscription id -> channel id
  let total = 0;
  let stalled = false;

  client.on("error", (e) => report.errors.push(String(e && e.message ? e.message : e)));
  client.on("close", () => { report.closed = true; });
  client.on("serverInfo", (info) => { report.serverInfo = info; });
  client.on("status", (s) => report.statuses.push({ level: s.level, message: s.message }));
  client.on("advertise", (list) => {
    for (const c of list) {
      const entry = { topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
                      schemaEncoding: c.schemaEncoding, schemaBytes: c.schema.length };
      try {
        entry.reader = new MessageReader(c.schemaName, parseIDL(c.schema));
      } catch (e) {
        entry.schemaError = String(e.message);
      }
      channels.set(c.id, entry);
      const { reader, ...printable } = entry;
      report.channels[c.id] = printable;
    }
  });
  client.on("unadvertise", (ids) => {
    for (const id of ids) {
      if (report.channels[id]) report.channels[id].unadvertised = true;
      channels.delete(id);
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const channelId = subs.get(subscriptionId);
    const ch = channels.get(channelId);
    const topic = ch ? ch.topic : `unknown subscription ${subscriptionId}`;
    const r = (report.received[topic] ??= { count: 0, decodeErrors: 0, bytes: 0 });
    r.count += 1;
    r.bytes += data.byteLength;
    r.lastReceiveNs = Number(timestamp);
    const now = Date.now();
    r.firstMs ??= now;
    r.lastMs = now;
    total += 1;
    if (ch && ch.reader && (r.count === 1 || r.count % 10 === 0)) {
      try {
        const msg = ch.reader.readMessage(new Uint8Array(data.buffer, data.byteOffset,
                                                          data.byteLength));
        r.last = summarise(msg);
      } catch (e) {
        r.decodeErrors += 1;
        r.decodeError = String(e.message);
      }
    }
    if (args.stallAfter !== undefined && !stalled && total >= args.stallAfter) {
      stalled = true;
      report.stalledAtMs = now;
      ws._socket.pause();  // stop reading: the server's queue for this client fills up
    }
  });

  await new Promise((resolve, reject) => {
    client.on("open", resolve);
    ws.on("error", reject);
  });
  if (args.probeErrors) {
    client.subscribe(987654);  // no such channel
    client.unsubscribe(4242);  // no such subscription
    ws.send(JSON.stringify({ op: "getParameters", parameterNames: [] }));  // not offered
    ws.send("not json");
  }
  const advertised = () => new Set([...channels.values()].map((c) => c.topic));
  const deadline = Date.now() + args.waitSeconds * 1000;
  const wanted = args.waitTopics ?? args.topics;
  while (Date.now() < deadline && !wanted.every((t) => advertised().has(t))) await sleep(50);
  report.missingTopics = wanted.filter((t) => !advertised().has(t));
  for (const [id, c] of channels) {
    if (args.all || args.topics.includes(c.topic)) subs.set(client.subscribe(id), id);
  }
  report.subscribedMs = Date.now();
  await sleep(args.seconds * 1000);
  if (stalled) {
    ws._socket.resume();
    report.resumedMs = Date.now();
    await sleep(args.drainSeconds * 1000);
  }
  for (const id of subs.keys()) client.unsubscribe(id);
  await sleep(100);
  client.close();
  for (const r of Object.values(report.received)) {
    const span = (r.lastMs - r.firstMs) / 1000;
    r.rateHz = span > 0 ? (r.count - 1) / span : 0;
  }
  return report;
}

async function main() {
  const args = parseArgs(process.argv);
  const reports = await Promise.all(
      Array.from({ length: args.clients }, (_, i) => runClient(args, i)));
  process.stdout.write(JSON.stringify({ clients: reports }) + "\n");
  process.exit(0);
}

main().catch((e) => {
  process.stdout.write(JSON.stringify({ fatal: String(e && e.message ? e.message : e) }) + "\n");
  process.exit(1);
});
