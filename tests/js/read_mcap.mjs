// Reads a bearing-nav recording with Foxglove's own MCAP reader
// (@mcap/core's McapIndexedReader) and decodes every message as Foxglove
// would: `/scene` with protobufjs from the FileDescriptorSet embedded in the
// file, every `bn.*` channel with JSON.parse.
//
//   node read_mcap.mjs FILE.mcap [METHODS]
//
// METHODS (default `deghat,sui`) are the methods the recording was made
// with (`bn-cli simulate nonholonomic --methods METHODS --mcap FILE.mcap`).
// Exits 0 when every check passes, 1 with a message otherwise.

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import {
  EPOCH_NS,
  check,
  checkJson,
  checkScene,
  expectedChannels,
  run,
  sceneDecoder,
} from "./scene.mjs";

/** An @mcap/core IReadable over an open file. */
function readable(handle, size) {
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buffer = new Uint8Array(Number(length));
      const { bytesRead } = await handle.read(buffer, 0, buffer.length, Number(offset));
      check(bytesRead === buffer.length, `short read at ${offset}`);
      return buffer;
    },
  };
}

await run("read_mcap", async () => {
  const [file, methodList = "deghat,sui"] = process.argv.slice(2);
  check(file !== undefined, "usage: node read_mcap.mjs FILE.mcap [METHODS]");
  const methods = methodList.split(",");
  const handle = await open(file);
  try {
    const { size } = await handle.stat();
    const reader = await McapIndexedReader.Initialize({ readable: readable(handle, size) });
    check(reader.header.profile === "bearing-nav", `profile ${reader.header.profile}`);

    // Channels and schemas: exactly the expected ones.
    const want = expectedChannels(methods);
    const topics = new Map();
    for (const channel of reader.channelsById.values()) {
      const schema = reader.schemasById.get(channel.schemaId);
      check(schema !== undefined, `${channel.topic}: no schema ${channel.schemaId}`);
      check(want.has(channel.topic), `unexpected channel ${channel.topic}`);
      const got = [channel.messageEncoding, schema.name, schema.encoding];
      check(
        JSON.stringify(got) === JSON.stringify(want.get(channel.topic)),
        `${channel.topic}: [encoding, schema, schema encoding] ${JSON.stringify(got)}, ` +
          `expected ${JSON.stringify(want.get(channel.topic))}`,
      );
      check(!topics.has(channel.topic), `${channel.topic}: two channels`);
      topics.set(channel.topic, { channel, schema });
    }
    check(
      topics.size === want.size,
      `channels ${[...topics.keys()]}, expected ${[...want.keys()]}`,
    );
    for (const { schema } of topics.values()) {
      if (schema.encoding === "jsonschema") {
        const body = JSON.parse(new TextDecoder().decode(schema.data));
        check(body.type === "object", `${schema.name}: not an object schema`);
      }
    }
    const decodeScene = sceneDecoder(topics.get("/scene").schema.data);

    // Every message: steps 0.. in order on every channel, all channels of
    // a step at one log time, step 0 at the epoch.
    const textDecoder = new TextDecoder();
    const steps = new Map([...want.keys()].map((t) => [t, 0]));
    const stepTimes = [];
    let messages = 0;
    for await (const message of reader.readMessages()) {
      const topic = reader.channelsById.get(message.channelId).topic;
      const k = steps.get(topic);
      const where = `${topic} message ${k}`;
      check(
        message.publishTime === message.logTime,
        `${where}: publish time ${message.publishTime} != log time ${message.logTime}`,
      );
      if (k === stepTimes.length) {
        stepTimes.push(message.logTime);
      }
      check(
        message.logTime === stepTimes[k],
        `${where}: log time ${message.logTime}, the step's other channels ${stepTimes[k]}`,
      );
      if (topic === "/scene") {
        checkScene(decodeScene(message.data), message.logTime, methods, where);
      } else {
        checkJson(JSON.parse(textDecoder.decode(message.data)), topic, k, where);
      }
      steps.set(topic, k + 1);
      messages += 1;
    }
    const n = stepTimes.length;
    check(n > 1, `${n} steps recorded`);
    for (const [topic, k] of steps) {
      check(k === n, `${topic}: ${k} messages, ${n} steps`);
    }
    check(stepTimes[0] === EPOCH_NS, `step 0 at ${stepTimes[0]} ns, not the epoch`);
    for (let k = 1; k < n; k += 1) {
      check(stepTimes[k] > stepTimes[k - 1], `step ${k} not after step ${k - 1}`);
    }
    check(reader.statistics !== undefined, "no statistics record");
    check(
      reader.statistics.messageCount === BigInt(messages),
      `statistics count ${reader.statistics.messageCount} messages, read ${messages}`,
    );
    console.log(
      `read_mcap: ${file}: ${messages} messages on ${topics.size} channels, ${n} steps, ` +
        `every /scene decoded as foxglove.SceneUpdate from the embedded FileDescriptorSet`,
    );
  } finally {
    await handle.close();
  }
});
