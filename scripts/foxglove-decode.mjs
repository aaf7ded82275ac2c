// Decodes every message of an imarl recording with Foxglove's own ROS 2
// libraries (@foxglove/rosmsg parses the ros2msg schema text,
// @foxglove/rosmsg2-serialization reads the CDR), as the Foxglove app does,
// and prints per channel the count and the last message as JSON.
// Usage: npm install @foxglove/rosmsg @foxglove/rosmsg2-serialization @mcap/core
//        node scripts/foxglove-decode.mjs DIR/run.mcap
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const reader = new McapStreamReader();
reader.append(readFileSync(process.argv[2]));
const schemas = new Map();
const channels = new Map();
const seen = new Map();
for (let r; (r = reader.nextRecord()); ) {
  if (r.type === "Schema") {
    schemas.set(r.id, r);
  } else if (r.type === "Channel") {
    const s = schemas.get(r.schemaId);
    if (r.messageEncoding !== "cdr" || s.encoding !== "ros2msg") {
      throw new Error(`${r.topic}: ${r.messageEncoding}/${s.encoding}`);
    }
    const defs = parse(new TextDecoder().decode(s.data), { ros2: true });
    channels.set(r.id, { topic: r.topic, schema: s.name, reader: new MessageReader(defs) });
  } else if (r.type === "Message") {
    const c = channels.get(r.channelId);
    const m = c.reader.readMessage(r.data);
    const entry = seen.get(c.topic) ?? { schema: c.schema, count: 0, ticks: [] };
    entry.count += 1;
    if (typeof m.tick === "bigint") entry.ticks.push(m.tick);
    entry.last = m;
    seen.set(c.topic, entry);
  }
}
const json = (v) => JSON.stringify(v, (_, x) => (typeof x === "bigint" ? Number(x) : x));
for (const [topic, e] of seen) {
  const gaps = e.ticks.filter((t, i) => i > 0 && t < e.ticks[i - 1]).length;
  console.log(`${topic} ${e.schema} ${e.count} messages, ticks going back ${gaps}`);
  console.log(`  last ${json(e.last).slice(0, 300)}`);
}
