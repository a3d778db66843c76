#!/usr/bin/env node
// Reads an MCAP file with readers helimap did not write: @mcap/core (the format's
// own TypeScript reader, through its index), fzstd (zstd) and Foxglove's OMG IDL
// parser and CDR/XCDR2 deserializer, using only what the file carries (each
// channel's schema: the IDL text and the type's name).
// Channels: "cdr" with an "omgidl" schema (decoded by @foxglove/omgidl-serialization)
// or "json" with a "jsonschema" one (JSON.parse).
// usage: node mcap_check.js FILE.mcap [--json]
//   prints the channels ("channel ID TOPIC SCHEMA ENCODING"), the statistics, and
//   per topic "decoded TOPIC N" / "undecoded TOPIC N first: WHY"; with --json also
//   every decoded message as one JSON line {"topic","log_time","publish_time",
//   "sequence","msg"} (64-bit integers with every digit); exit 1 when the file
//   cannot be read, naming the fault.
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { decompress } = require("fzstd");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");

async function main() {
  const [path, flag] = process.argv.slice(2);
  if (!path) throw new Error("usage: node mcap_check.js FILE.mcap [--json]");
  const fd = fs.openSync(path, "r");
  const size = BigInt(fs.fstatSync(fd).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.length);
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: { zstd: (data, _size) => decompress(data) },
  });
  const readers = new Map();
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema) throw new Error(`channel ${ch.topic} has no schema`);
    const text = new TextDecoder().decode(schema.data);
    if (schema.encoding === "omgidl" && ch.messageEncoding === "cdr") {
      readers.set(id, { topic: ch.topic, reader: new MessageReader(schema.name, parseIDL(text)) });
    } else if (schema.encoding === "jsonschema" && ch.messageEncoding === "json") {
      JSON.parse(text); // the schema must be JSON
      // printed as recorded: JSON.parse keeps no more than 53 bits of an integer (64-bit members lose digits)
      readers.set(id, {
        topic: ch.topic,
        reader: {
          readMessage: (d) => {
            const t = new TextDecoder().decode(d);
            JSON.parse(t);
            return { rawJson: t };
          },
        },
      });
    } else {
      throw new Error(`channel ${ch.topic}: schema encoding ${schema.encoding}, message encoding ${ch.messageEncoding}`);
    }
    console.log(`channel ${id} ${ch.topic} ${schema.name} ${ch.messageEncoding}`);
  }
  const stats = reader.statistics;
  console.log(`statistics messages ${stats ? stats.messageCount : "none"} chunks ${reader.chunkIndexes.length}`);
  const counts = new Map();
  const failed = new Map();
  const firstError = new Map();
  for await (const m of reader.readMessages()) {
    const r = readers.get(m.channelId);
    let msg;
    try {
      msg = r.reader.readMessage(m.data);
    } catch (e) {
      failed.set(r.topic, (failed.get(r.topic) || 0) + 1);
      if (!firstError.has(r.topic)) firstError.set(r.topic, `message ${m.sequence} (${m.data.length} bytes): ${e.message}`);
      continue;
    }
    counts.set(r.topic, (counts.get(r.topic) || 0) + 1);
    if (flag === "--json") {
      // 64-bit integers with every digit (as helimap-topic prints them), typed arrays as arrays
      const line = JSON.stringify(
        { topic: r.topic, log_time: m.logTime, publish_time: m.publishTime, sequence: m.sequence, msg },
        (_k, v) =>
          typeof v === "bigint" ? `@int:${v}@` : ArrayBuffer.isView(v) ? Array.from(v, (x) => (typeof x === "bigint" ? `@int:${x}@` : x)) : v,
      );
      console.log(line.replace(/"@int:(-?[0-9]+)@"/g, "$1").replace(/\{"rawJson":"(.*)"\}\}$/, (_m, t) => JSON.parse(`"${t}"`) + "}"));
    }
  }
  // the whole file again, record by record, with every CRC checked (chunks, data section, summary)
  const stream = new McapStreamReader({
    decompressHandlers: { zstd: (data, _size) => decompress(data) },
    validateCrcs: true,
  });
  stream.append(fs.readFileSync(path));
  let streamed = 0;
  let footer = false;
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === "Message") ++streamed;
    if (rec.type === "Footer") footer = true;
  }
  if (!stream.done() || !footer) throw new Error("the stream reader did not reach the footer");
  console.log(`streamed messages ${streamed} crcs checked`);
  for (const [t, n] of counts) console.log(`decoded ${t} ${n}`);
  for (const [t, n] of failed) console.log(`undecoded ${t} ${n} first: ${firstError.get(t)}`);
  fs.closeSync(fd);
}

main().catch((e) => {
  console.error(`mcap_check: ${e.stack || e}`);
  process.exit(1);
});
