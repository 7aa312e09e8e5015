// Read a rig MCAP log with @mcap/core: the indexed reader (needs a complete file) or the stream
// reader (works on killed files). Prints one JSON object on stdout:
// {mode, topics: {topic: count}, metadata: [names], attachments: [names], firstSeq, lastSeq,
//  schemaEncodings: [...], messageEncodings: [...], errors: n}
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");

async function indexed(path) {
  const fd = fs.openSync(path, "r");
  const size = BigInt(fs.fstatSync(fd).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable });
  const out = { mode: "indexed", topics: {}, metadata: [], attachments: [], schemaEncodings: [],
    messageEncodings: [], firstSeq: {}, lastSeq: {}, errors: 0 };
  const topicOf = new Map();
  for (const [id, ch] of reader.channelsById) {
    topicOf.set(id, ch.topic);
    out.messageEncodings.push(ch.messageEncoding);
  }
  for (const [, s] of reader.schemasById) out.schemaEncodings.push(s.encoding);
  const dec = new TextDecoder();
  for await (const msg of reader.readMessages()) {
    const topic = topicOf.get(msg.channelId);
    out.topics[topic] = (out.topics[topic] || 0) + 1;
    const obj = JSON.parse(dec.decode(msg.data));
    if (!(topic in out.firstSeq)) out.firstSeq[topic] = obj.seq;
    out.lastSeq[topic] = obj.seq;
  }
  for await (const m of reader.readMetadata()) out.metadata.push(m.name);
  for await (const a of reader.readAttachments()) out.attachments.push(a.name);
  out.messageCount = Number(reader.statistics ? reader.statistics.messageCount : -1);
  fs.closeSync(fd);
  return out;
}

function stream(path) {
  const reader = new McapStreamReader({ validateCrcs: true });
  reader.append(new Uint8Array(fs.readFileSync(path)));
  const out = { mode: "stream", topics: {}, metadata: [], attachments: [], schemaEncodings: [],
    messageEncodings: [], firstSeq: {}, lastSeq: {}, errors: 0 };
  const topicOf = new Map();
  const dec = new TextDecoder();
  for (;;) {
    let rec;
    try {
      rec = reader.nextRecord();
    } catch (e) {
      out.errors += 1;
      break;
    }
    if (rec === undefined) break;
    if (rec.type === "Channel") { topicOf.set(rec.id, rec.topic); out.messageEncodings.push(rec.messageEncoding); }
    else if (rec.type === "Schema") out.schemaEncodings.push(rec.encoding);
    else if (rec.type === "Metadata") out.metadata.push(rec.name);
    else if (rec.type === "Attachment") out.attachments.push(rec.name);
    else if (rec.type === "Message") {
      const topic = topicOf.get(rec.channelId);
      out.topics[topic] = (out.topics[topic] || 0) + 1;
      const obj = JSON.parse(dec.decode(rec.data));
      if (!(topic in out.firstSeq)) out.firstSeq[topic] = obj.seq;
      out.lastSeq[topic] = obj.seq;
    }
  }
  out.done = reader.done();
  return out;
}

(async () => {
  const [mode, path] = process.argv.slice(2);
  const out = mode === "stream" ? stream(path) : await indexed(path);
  process.stdout.write(JSON.stringify(out) + "\n");
})().catch((e) => {
  process.stderr.write(String(e && e.stack ? e.stack : e) + "\n");
  process.exit(1);
});
