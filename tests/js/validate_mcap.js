// Validate every message of a rig MCAP log against the JSON schema its channel names, with
// ajv's JSON Schema 2020-12 validator in strict mode (ajv's default: an unknown keyword, a
// non-standard format or an ambiguous type is an error when the schema is compiled). The file
// is read with @mcap/core's stream reader, so a killed log (no summary, a torn last chunk) is
// read up to its last complete record. Prints one JSON object on stdout:
// {topics: {topic: messages}, invalid: {topic: count}, firstErrors: [...], schemaErrors: [...],
//  truncated: bool}
"use strict";
const fs = require("fs");
const { McapStreamReader } = require("@mcap/core");
const Ajv2020 = require("ajv/dist/2020").default;

const path = process.argv[2];
const ajv = new Ajv2020({ strict: true, allErrors: true });
const reader = new McapStreamReader({ validateCrcs: true });
reader.append(new Uint8Array(fs.readFileSync(path)));
const dec = new TextDecoder();
const schemas = new Map(); // schema id -> compiled validator
const channels = new Map(); // channel id -> {topic, validate}
const out = { topics: {}, invalid: {}, firstErrors: [], schemaErrors: [], truncated: false };
for (;;) {
  let rec;
  try {
    rec = reader.nextRecord();
  } catch (e) {
    out.truncated = true; // a killed log's torn end
    break;
  }
  if (rec === undefined) {
    out.truncated = !reader.done();
    break;
  }
  if (rec.type === "Schema") {
    try {
      schemas.set(rec.id, ajv.compile(JSON.parse(dec.decode(rec.data))));
    } catch (e) {
      out.schemaErrors.push(`${rec.name}: ${e.message}`);
    }
  } else if (rec.type === "Channel") {
    channels.set(rec.id, { topic: rec.topic, validate: schemas.get(rec.schemaId) });
  } else if (rec.type === "Message") {
    const ch = channels.get(rec.channelId);
    out.topics[ch.topic] = (out.topics[ch.topic] || 0) + 1;
    const msg = JSON.parse(dec.decode(rec.data));
    if (!ch.validate || !ch.validate(msg)) {
      out.invalid[ch.topic] = (out.invalid[ch.topic] || 0) + 1;
      if (out.firstErrors.length < 5) {
        out.firstErrors.push({ topic: ch.topic, errors: ch.validate ? ch.validate.errors : "no schema", msg });
      }
    }
  }
}
process.stdout.write(JSON.stringify(out));
