// What live_client.mjs and read_mcap.mjs share: the channels bearing-nav
// publishes, a `foxglove.SceneUpdate` decoder built with protobufjs from the
// FileDescriptorSet the server or the recording carries, and the checks on
// each decoded message.

import protobuf from "protobufjs";
// Adds `Root.fromDescriptor` (a FileDescriptorSet to a protobufjs Root).
import "protobufjs/ext/descriptor/index.js";

/** The recordings' epoch (2000-01-01T00:00:00Z), ns after the Unix epoch. */
export const EPOCH_NS = 946_684_800n * 1_000_000_000n;

/** Thrown by every check: the scripts print its message and exit 1. */
export class CheckError extends Error {}

/** Fails with `message` unless `condition` holds. */
export function check(condition, message) {
  if (!condition) {
    throw new CheckError(message);
  }
}

/**
 * The channels of a run of `methods`: topic -> [message encoding, schema
 * name, schema encoding].
 */
export function expectedChannels(methods) {
  const channels = new Map([
    ["/scene", ["protobuf", "foxglove.SceneUpdate", "protobuf"]],
    ["/truth", ["json", "bn.Truth", "jsonschema"]],
  ]);
  for (const m of methods) {
    channels.set(`/errors/${m}`, ["json", "bn.StepErrors", "jsonschema"]);
    channels.set(`/observations/${m}`, ["json", "bn.Observation", "jsonschema"]);
  }
  return channels;
}

/** The entity ids of a `/scene` message of a run of `methods`. */
export function expectedEntities(methods) {
  return [
    "target",
    ...methods.flatMap((m) => [`${m}/agent`, `${m}/bearing`, `${m}/estimate`]),
  ].sort();
}

/**
 * A decoder of `foxglove.SceneUpdate` from `descriptorSet`, the bytes of a
 * protobuf FileDescriptorSet; it returns plain objects (64-bit integers as
 * decimal strings).
 */
export function sceneDecoder(descriptorSet) {
  const root = protobuf.Root.fromDescriptor(descriptorSet);
  const type = root.lookupType("foxglove.SceneUpdate");
  return (bytes) =>
    type.toObject(type.decode(bytes), { longs: String, defaults: true });
}

/** A `google.protobuf.Timestamp` as decoded by `sceneDecoder`, in ns. */
function nanos(timestamp) {
  return BigInt(timestamp.seconds) * 1_000_000_000n + BigInt(timestamp.nanos);
}

/**
 * Checks a decoded `/scene` message logged at `logTime` (ns, a BigInt): the
 * entities of every method, each in frame `world` and stamped `logTime`.
 */
export function checkScene(update, logTime, methods, where) {
  const ids = update.entities.map((e) => e.id).sort();
  const want = expectedEntities(methods);
  check(
    JSON.stringify(ids) === JSON.stringify(want),
    `${where}: entities ${JSON.stringify(ids)}, expected ${JSON.stringify(want)}`,
  );
  for (const e of update.entities) {
    const frame = e.frame_id ?? e.frameId;
    check(frame === "world", `${where}: entity ${e.id} in frame ${frame}, not world`);
    check(e.timestamp != null, `${where}: entity ${e.id} has no timestamp`);
    const t = nanos(e.timestamp);
    check(
      t === logTime,
      `${where}: entity ${e.id} stamped ${t} ns, logged at ${logTime} ns`,
    );
  }
  const target = update.entities.find((e) => e.id === "target");
  check(target.spheres.length === 1, `${where}: the target is not one sphere`);
}

/**
 * Checks a JSON-parsed `bn.*` message of `topic`, logged at step `step`:
 * its `step` field, and that the fields of its schema are there.
 */
export function checkJson(value, topic, step, where) {
  check(value.step === step, `${where}: step ${value.step}, expected ${step}`);
  const fields = topic.startsWith("/errors/")
    ? ["control", "estimation", "range"]
    : topic.startsWith("/observations/")
      ? ["bearing", "agent_velocity", "agent_position"]
      : ["target_position", "target_velocity"];
  for (const f of fields) {
    check(value[f] !== undefined, `${where}: no field ${f}`);
  }
}

/**
 * Runs `main`, then exits: 0, or 1 with the message of a failed check (the
 * stack of any other error); a connection left open does not keep it up.
 */
export async function run(name, main) {
  try {
    await main();
  } catch (e) {
    const message = e instanceof CheckError ? e.message : (e?.stack ?? String(e));
    console.error(`${name}: FAILED: ${message}`);
    process.exit(1);
  }
  process.exit(0);
}
