// Read a syncobs MCAP run log with readers we did not write and print a JSON summary.
//
//   node read_mcap.mjs FILE.mcap
//
// The file is opened with @mcap/core's McapIndexedReader (zstd chunks decompressed
// by fzstd); for every channel a protobufjs Root is built from the schema's
// serialized FileDescriptorSet alone, and every message is decoded with it.
// Nothing from syncobs is used: this is what Foxglove or any generic tool sees.
//
// Output (stdout, one JSON object):
//   header: {profile, library}
//   topics: {topic: {count, schema, schema_encoding, message_encoding, type, fields,
//                    unknown_fields, decode_errors, first_t, last_t, channel_metadata,
//                    // block topics only:
//                    samples, signals, signal_lengths_ok, first_steps_contiguous,
//                    instances, step, signal_stats: {name: {first, last, sum, finite}},
//                    // syncobs.Health topics only: every message decoded, in file order
//                    messages: [{t, instance, kind, contact, sample, synchronized, count, g_pre, reason}]}}
//   statistics: {message_count, channel_count, schema_count, chunk_count, ...}
//   metadata: {name: {key: value}}     (every metadata record; "syncobs" among them)
//   attachments: {name: {media_type, size}}
import { open } from "node:fs/promises";

import { McapIndexedReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor.js";

const path = process.argv[2];
if (!path) {
  console.error("usage: node read_mcap.mjs FILE.mcap");
  process.exit(2);
}

const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    let done = 0;
    while (done < buf.length) {
      const { bytesRead } = await handle.read(buf, done, buf.length - done, Number(offset) + done);
      if (bytesRead === 0) throw new Error(`short read at ${offset}`);
      done += bytesRead;
    }
    return buf;
  },
};

const decompressHandlers = {
  zstd: (buffer, decompressedSize) => {
    const out = zstdDecompress(buffer, new Uint8Array(Number(decompressedSize)));
    if (BigInt(out.length) !== decompressedSize) {
      throw new Error(`zstd chunk decompressed to ${out.length} bytes, expected ${decompressedSize}`);
    }
    return out;
  },
};

const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });

// One protobufjs type per schema, from the FileDescriptorSet only.
const typesBySchema = new Map();
const schemaErrors = {};
for (const [id, schema] of reader.schemasById) {
  try {
    if (schema.encoding !== "protobuf") throw new Error(`schema encoding ${schema.encoding}`);
    const root = protobuf.Root.fromDescriptor(schema.data, { keepCase: true });
    root.resolveAll();
    typesBySchema.set(id, root.lookupType(schema.name));
  } catch (err) {
    schemaErrors[schema.name] = String(err);
  }
}

// Field numbers present on the wire that the schema does not declare (protobufjs skips them silently).
function unknownFields(type, data) {
  const r = protobuf.Reader.create(data);
  const unknown = [];
  while (r.pos < r.len) {
    const tag = r.uint32();
    const id = tag >>> 3;
    if (!type.fieldsById[id]) unknown.push(id);
    r.skipType(tag & 7);
  }
  return unknown;
}

const toNumber = (v) => (v !== null && typeof v === "object" && "toNumber" in v ? v.toNumber() : Number(v));

const topics = {};
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  const type = typesBySchema.get(channel.schemaId);
  topics[channel.topic] = {
    count: 0,
    schema: schema ? schema.name : null,
    schema_encoding: schema ? schema.encoding : null,
    message_encoding: channel.messageEncoding,
    type: type ? type.fullName.replace(/^\./, "") : null,
    fields: type ? type.fieldsArray.map((f) => f.name) : [],
    field_types: type ? Object.fromEntries(type.fieldsArray.map((f) => [f.name, `${f.repeated ? "repeated " : ""}${f.type}`])) : {},
    unknown_fields: 0,
    decode_errors: [],
    first_t: null,
    last_t: null,
    channel_metadata: Object.fromEntries(channel.metadata),
    schema_error: schema ? schemaErrors[schema.name] ?? null : "missing schema",
  };
}

// log_time - publish_time of a channel's messages: the run's wall-clock origin (channel metadata)
const origin = (channel) => BigInt(channel.metadata.get("log_time_origin_ns") ?? "0");
const originOf = Object.fromEntries([...reader.channelsById.values()].map((c) => [c.topic, origin(c)]));

const blocks = {}; // topic -> [{first_step, t, signals}]
for await (const message of reader.readMessages({ validateCrcs: true })) {
  const channel = reader.channelsById.get(message.channelId);
  const entry = topics[channel.topic];
  entry.count += 1;
  const type = typesBySchema.get(channel.schemaId);
  if (!type) continue;
  let decoded;
  try {
    decoded = type.decode(message.data);
    const err = type.verify(decoded);
    if (err) throw new Error(`verify: ${err}`);
  } catch (err) {
    if (entry.decode_errors.length < 5) entry.decode_errors.push(String(err));
    continue;
  }
  entry.unknown_fields += unknownFields(type, message.data).length;
  const obj = type.toObject(decoded, { defaults: true, longs: Number, arrays: true });
  if (type.name === "Block") {
    const t = obj.t;
    (blocks[channel.topic] ??= []).push({
      log_time: message.logTime,
      publish_time: message.publishTime,
      first_step: toNumber(obj.first_step),
      instance: obj.instance,
      step: obj.step,
      t,
      signals: obj.signals.map((s) => ({ name: s.name, values: s.values })),
    });
  } else {
    const t = obj.t;
    if (type.name === "Health") (entry.messages ??= []).push(obj);
    if (entry.first_t === null || t < entry.first_t) entry.first_t = t;
    if (entry.last_t === null || t > entry.last_t) entry.last_t = t;
    // publish_time is the sample time in ns, log_time the run's wall-clock origin plus it
    if (BigInt(Math.round(t * 1e9)) !== message.publishTime && entry.decode_errors.length < 5) {
      entry.decode_errors.push(`publish_time ${message.publishTime} != t ${t}`);
    }
    if (message.logTime - message.publishTime !== origin(channel) && entry.decode_errors.length < 5) {
      entry.decode_errors.push(`log_time ${message.logTime} != origin + publish_time ${message.publishTime}`);
    }
  }
}

for (const [topic, items] of Object.entries(blocks)) {
  const entry = topics[topic];
  items.sort((a, b) => a.first_step - b.first_step);
  let contiguous = true;
  let lengthsOk = true;
  let logTimesOk = true;
  let next = items[0].first_step;
  const names = items[0].signals.map((s) => s.name);
  const stats = Object.fromEntries(names.map((n) => [n, { first: null, last: null, sum: 0, finite: true }]));
  let samples = 0;
  for (const item of items) {
    if (item.first_step !== next) contiguous = false;
    next = item.first_step + item.t.length;
    samples += item.t.length;
    if (item.t.length && BigInt(Math.round(item.t[0] * 1e9)) !== item.publish_time) logTimesOk = false;
    if (item.log_time - item.publish_time !== originOf[topic]) logTimesOk = false;
    const itemNames = item.signals.map((s) => s.name);
    if (JSON.stringify(itemNames) !== JSON.stringify(names)) lengthsOk = false;
    for (const s of item.signals) {
      if (s.values.length !== item.t.length) lengthsOk = false;
      const st = stats[s.name];
      if (!st) continue;
      for (const v of s.values) {
        if (st.first === null) st.first = v;
        st.last = v;
        st.sum += v;
        if (!Number.isFinite(v)) st.finite = false;
      }
    }
  }
  Object.assign(entry, {
    samples,
    first_t: items[0].t.length ? items[0].t[0] : null,
    last_t: items.at(-1).t.length ? items.at(-1).t.at(-1) : null,
    signals: names,
    signal_lengths_ok: lengthsOk,
    first_steps_contiguous: contiguous,
    first_step: items[0].first_step,
    log_times_ok: logTimesOk,
    instances: [...new Set(items.map((i) => i.instance))],
    steps: [...new Set(items.map((i) => i.step))],
    signal_stats: stats,
  });
}

const metadata = {};
for await (const record of reader.readMetadata()) {
  metadata[record.name] = Object.fromEntries(record.metadata);
}

const attachments = {};
for await (const a of reader.readAttachments({ validateCrcs: true })) {
  attachments[a.name] = { media_type: a.mediaType, size: a.data.length };
}

const s = reader.statistics;
const statistics = s
  ? {
      message_count: Number(s.messageCount),
      schema_count: s.schemaCount,
      channel_count: s.channelCount,
      attachment_count: s.attachmentCount,
      metadata_count: s.metadataCount,
      chunk_count: s.chunkCount,
      message_start_time: s.messageStartTime.toString(),
      message_end_time: s.messageEndTime.toString(),
      channel_message_counts: Object.fromEntries(
        [...s.channelMessageCounts].map(([id, n]) => [reader.channelsById.get(id).topic, Number(n)]),
      ),
    }
  : null;

await handle.close();
process.stdout.write(
  JSON.stringify({
    header: { profile: reader.header.profile, library: reader.header.library },
    compression: [...new Set(reader.chunkIndexes.map((c) => c.compression))],
    schema_errors: schemaErrors,
    topics,
    statistics,
    metadata,
    attachments,
  }, null, 1) + "\n",
);
