// Decode every message of MCAP recordings the way Foxglove does: @mcap/core's indexed reader,
// @foxglove/rosmsg's ros2msg parser, @foxglove/rosmsg2-serialization's MessageReader. Not
// part of the test suite (it needs npm); by hand, outside the repository:
//   mkdir -p /tmp/foxcheck && cd /tmp/foxcheck && npm init -y && \
//     npm install @mcap/core @foxglove/rosmsg2-serialization @foxglove/rosmsg fzstd
//   cp scripts/foxglove_check.mjs /tmp/foxcheck/ && node /tmp/foxcheck/foxglove_check.mjs RUN.mcap...
// Prints one JSON line per file: messages, decode errors, counts per topic, a /tf sample,
// the /robot_description length and the command layout's labels.
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { decompress as zstd } from "fzstd";
import fs from "node:fs/promises";

const handlers = { zstd: (buf, size) => zstd(buf, new Uint8Array(Number(size))) };
for (const path of process.argv.slice(2)) {
  const fh = await fs.open(path, "r");
  const readable = {
    size: async () => BigInt((await fh.stat()).size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: handlers });
  const readers = new Map();
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(id, new MessageReader(defs));
  }
  const counts = {}; let errors = 0; let total = 0; const firstErr = [];
  const samples = {};
  for await (const msg of reader.readMessages()) {
    const topic = reader.channelsById.get(msg.channelId).topic;
    total++;
    try {
      const m = readers.get(msg.channelId).readMessage(msg.data);
      counts[topic] = (counts[topic] ?? 0) + 1;
      if (!(topic in samples)) samples[topic] = m;
    } catch (e) { errors++; if (firstErr.length < 3) firstErr.push(`${topic}: ${e}`); }
  }
  const tf = samples["/tf"]?.transforms?.[0];
  console.log(JSON.stringify({ path, total, errors, counts, firstErr,
    tf: tf && { parent: tf.header.frame_id, child: tf.child_frame_id, t: tf.transform.translation },
    description_chars: samples["/robot_description"]?.data?.length,
    command_dims: samples["/controller/commands"]?.layout?.dim?.map((d) => d.label) }));
  await fh.close();
}
