// Watch a Foxglove WebSocket server with Foxglove's own client, @foxglove/ws-protocol's
// FoxgloveClient over the `ws` package, given the subprotocol docs/rig.md names
// ("foxglove.sdk.v1"; the client's default, foxglove.websocket.v1, is refused by the server).
// Subscribes to every channel it is told of, counts each topic's messages with their first and
// last arrival times [s], keeps each json topic's first message and the last status. Prints
// "subscribed N" on stderr once it has subscribed to N channels, and one JSON object on stdout
// when the status says "ended" (then 0.3 s more for the last events), the server closes, or
// after SECONDS.
//
//   node fox_client.js URL SECONDS
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const url = process.argv[2];
const seconds = Number(process.argv[3] || 30);
const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const topicOf = new Map(); // subscription id -> topic
const jsonTopics = new Set(); // the channels with json encoding (foxglove.Log is protobuf)
const out = { subprotocol: null, channels: {}, counts: {}, first: {}, last: {}, samples: {},
  status: null, error: null };
const dec = new TextDecoder();
let done = false;

function finish() {
  if (done) return;
  done = true;
  process.stdout.write(JSON.stringify(out) + "\n");
  try { client.close(); } catch (e) { /* already closed */ }
  process.exit(0);
}

client.on("open", () => { out.subprotocol = ws.protocol; });
client.on("error", (e) => { out.error = String(e && e.message ? e.message : e); });
client.on("close", () => finish());
client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels[ch.topic] = { encoding: ch.encoding, schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding };
    topicOf.set(client.subscribe(ch.id), ch.topic);
    if (ch.encoding === "json") jsonTopics.add(ch.topic);
  }
  process.stderr.write(`subscribed ${topicOf.size}\n`);
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = topicOf.get(subscriptionId);
  if (topic === undefined) return;
  const now = performance.now() / 1000;
  out.counts[topic] = (out.counts[topic] || 0) + 1;
  if (!(topic in out.first)) {
    out.first[topic] = now;
    if (jsonTopics.has(topic)) out.samples[topic] = JSON.parse(dec.decode(data));
  }
  out.last[topic] = now;
  if (topic === "/bridge/status") {
    out.status = JSON.parse(dec.decode(data));
    if (out.status.state === "ended") setTimeout(finish, 300);
  }
});
setTimeout(finish, seconds * 1000);
