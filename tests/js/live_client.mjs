// `bn-cli simulate --live` read by Foxglove's own npm client
// (@foxglove/ws-protocol's FoxgloveClient over the `ws` WebSocket).
//
//   node live_client.mjs PATH/TO/bn-cli
//
// The binary must be built with `--features live`. The script starts
//   bn-cli simulate nonholonomic --steps 150 --methods deghat,sui --live
//     --live-port 0 --speed 6 --live-wait 60 --live-linger 0.5
// (three simulated seconds, as crates/bn-cli/tests/live.rs does), then
//   1. connects offering only the client's own default subprotocol,
//      FoxgloveClient.SUPPORTED_SUBPROTOCOL (`foxglove.websocket.v1`), and
//      requires the server to refuse it (HTTP 400): the Foxglove SDK's
//      server accepts only `foxglove.sdk.v1` and `foxglove.sdk.v1.1`, with
//      no option for more; should a later SDK accept it, this fails so that
//      docs/guide/foxglove.md and this check are updated;
//   2. connects offering `foxglove.sdk.v1`, checks the advertised channels,
//      subscribes to all, decodes every `/scene` message as
//      `foxglove.SceneUpdate` with protobufjs from the FileDescriptorSet the
//      server advertises and every JSON channel with JSON.parse, requires
//      every step on every channel (so a `/scene` message in each simulated
//      second 0, 1, 2), then waits for the server to close the connection
//      and the command to exit 0.
// Exits 0 when every check passes, 1 with a message otherwise; the child is
// killed on any failure, and the whole check times out after 120 s.

import { spawn } from "node:child_process";
import { createInterface } from "node:readline";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";
import {
  CheckError,
  EPOCH_NS,
  check,
  checkJson,
  checkScene,
  expectedChannels,
  run,
  sceneDecoder,
} from "./scene.mjs";

const { FoxgloveClient } = wsProtocol;

const METHODS = ["deghat", "sui"];
const STEPS = 150;
const ARGS = [
  "simulate",
  "nonholonomic",
  "--steps",
  String(STEPS),
  "--methods",
  METHODS.join(","),
  "--live",
  "--live-port",
  "0",
  "--speed",
  "6",
  "--live-wait",
  "60",
  "--live-linger",
  "0.5",
];
const TIMEOUT_MS = 120_000;
/** The subprotocol the Foxglove SDK's server speaks (foxglove-0.30.3). */
const SDK_SUBPROTOCOL = "foxglove.sdk.v1";

/** A promise and its resolve/reject. */
function deferred() {
  let resolve;
  let reject;
  const promise = new Promise((res, rej) => {
    resolve = res;
    reject = rej;
  });
  return { promise, resolve, reject };
}

/** Starts the binary; `port` resolves with the port it prints on stderr. */
function start(bin) {
  const child = spawn(bin, ARGS, { stdio: ["ignore", "ignore", "pipe"] });
  const stderr = [];
  const port = deferred();
  const exit = deferred();
  // Awaited only after the port; a failure before that is the port's.
  exit.promise.catch(() => {});
  child.on("error", (e) => {
    port.reject(new CheckError(`cannot run ${bin}: ${e.message}`));
    exit.reject(new CheckError(`cannot run ${bin}: ${e.message}`));
  });
  createInterface({ input: child.stderr }).on("line", (line) => {
    stderr.push(line);
    const m = /^live: serving on ws:\/\/[^;]*:(\d+);/.exec(line);
    if (m) {
      port.resolve(Number(m[1]));
    }
  });
  child.on("exit", (code, signal) => {
    exit.resolve({ code, signal });
    port.reject(
      new CheckError(`bn-cli exited (${code ?? signal}) before serving:\n${stderr.join("\n")}`),
    );
  });
  return { child, stderr, port: port.promise, exit: exit.promise };
}

/**
 * Connects with FoxgloveClient offering only the client's default
 * subprotocol; resolves with what happened (`opened`, or the error).
 */
function tryDefaultSubprotocol(url) {
  const done = deferred();
  const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  let error;
  client.on("open", () => {
    done.resolve({ opened: true, protocol: ws.protocol });
    client.close();
  });
  client.on("error", (e) => {
    error = e?.message ?? String(e);
  });
  client.on("close", () => done.resolve({ opened: false, error }));
  return done.promise;
}

/**
 * Connects offering `foxglove.sdk.v1`, subscribes to every channel and
 * checks every message until the server closes the connection; resolves
 * with what was received.
 */
function readLiveRun(url) {
  const done = deferred();
  const fail = (message) => done.reject(new CheckError(message));
  const guard =
    (f) =>
    (...args) => {
      try {
        f(...args);
      } catch (e) {
        done.reject(e);
      }
    };
  const ws = new WebSocket(url, [SDK_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  const want = expectedChannels(METHODS);
  const advertised = new Map(); // topic -> channel
  const bySubscription = new Map(); // subscription id -> topic
  const received = new Map([...want.keys()].map((t) => [t, []])); // topic -> log times
  const stepTimes = new Map(); // step -> log time, from the JSON channels
  let serverName;
  let decodeScene;
  let subscribed = false;

  client.on(
    "open",
    guard(() => {
      check(
        ws.protocol === SDK_SUBPROTOCOL,
        `negotiated subprotocol "${ws.protocol}", expected ${SDK_SUBPROTOCOL}`,
      );
    }),
  );
  client.on("error", (e) => fail(`client error: ${e?.message ?? e}`));
  client.on(
    "serverInfo",
    guard((info) => {
      serverName = info.name;
    }),
  );
  client.on(
    "advertise",
    guard((channels) => {
      for (const c of channels) {
        const expected = want.get(c.topic);
        check(expected !== undefined, `unexpected channel ${c.topic} advertised`);
        check(!advertised.has(c.topic), `${c.topic} advertised twice`);
        const got = [c.encoding, c.schemaName, c.schemaEncoding];
        check(
          JSON.stringify(got) === JSON.stringify(expected),
          `${c.topic}: [encoding, schema, schema encoding] ${JSON.stringify(got)}, ` +
            `expected ${JSON.stringify(expected)}`,
        );
        if (c.topic === "/scene") {
          // protobuf schemas are advertised as a base64 FileDescriptorSet.
          decodeScene = sceneDecoder(Buffer.from(c.schema, "base64"));
        } else {
          check(JSON.parse(c.schema).type === "object", `${c.topic}: not an object schema`);
        }
        advertised.set(c.topic, c);
      }
      // /scene last: the run starts when /scene has a subscriber, and by
      // then the server has the other subscriptions (sent first).
      if (!subscribed && advertised.size === want.size) {
        subscribed = true;
        const topics = [...want.keys()].filter((t) => t !== "/scene").concat("/scene");
        for (const topic of topics) {
          bySubscription.set(client.subscribe(advertised.get(topic).id), topic);
        }
      }
    }),
  );
  client.on(
    "message",
    guard(({ subscriptionId, timestamp, data }) => {
      const topic = bySubscription.get(subscriptionId);
      check(topic !== undefined, `a message on unknown subscription ${subscriptionId}`);
      const times = received.get(topic);
      const where = `${topic} message ${times.length}`;
      check(timestamp >= EPOCH_NS, `${where}: log time ${timestamp} before the epoch`);
      const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
      if (topic === "/scene") {
        checkScene(decodeScene(bytes), timestamp, METHODS, where);
      } else {
        const value = JSON.parse(new TextDecoder().decode(bytes));
        checkJson(value, topic, times.length, where);
        const at = stepTimes.get(value.step);
        check(
          at === undefined || at === timestamp,
          `${where}: step ${value.step} at ${timestamp} ns, on another channel at ${at} ns`,
        );
        stepTimes.set(value.step, timestamp);
      }
      times.push(timestamp);
    }),
  );
  client.on(
    "close",
    guard((event) => {
      check(subscribed, `the server closed (code ${event?.code}) before advertising every channel`);
      done.resolve({ serverName, received, stepTimes });
    }),
  );
  return { promise: done.promise, close: () => ws.terminate() };
}

await run("live_client", async () => {
  const [bin] = process.argv.slice(2);
  check(bin !== undefined, "usage: node live_client.mjs PATH/TO/bn-cli (built with --features live)");
  const server = start(bin);
  let live;
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(
      () => reject(new CheckError(`timed out after ${TIMEOUT_MS / 1000} s`)),
      TIMEOUT_MS,
    );
  });
  try {
    await Promise.race([
      timeout,
      (async () => {
        const port = await server.port;
        const url = `ws://127.0.0.1:${port}`;

        // 1. The client's default subprotocol.
        const refused = await tryDefaultSubprotocol(url);
        check(
          !refused.opened,
          `the server now accepts ${FoxgloveClient.SUPPORTED_SUBPROTOCOL} (negotiated ` +
            `"${refused.protocol}"): update this check and docs/guide/foxglove.md`,
        );
        check(
          /\b400\b/.test(refused.error ?? ""),
          `offering ${FoxgloveClient.SUPPORTED_SUBPROTOCOL}: expected HTTP 400, got ${refused.error}`,
        );
        console.log(
          `live_client: FoxgloveClient offering ${FoxgloveClient.SUPPORTED_SUBPROTOCOL} ` +
            `(its default) is refused: ${refused.error}`,
        );

        // 2. foxglove.sdk.v1: the whole run.
        live = readLiveRun(url);
        const { serverName, received, stepTimes } = await live.promise;
        const { code, signal } = await server.exit;
        check(
          code === 0,
          `bn-cli exited with ${code ?? signal}:\n${server.stderr.join("\n")}`,
        );
        check(serverName === "bearing-nav", `server name ${serverName}`);
        check(
          server.stderr.includes(`live: published ${STEPS} steps; server stopped`),
          `bn-cli did not report ${STEPS} steps published with a client at the start:\n` +
            server.stderr.join("\n"),
        );
        for (const [topic, times] of received) {
          check(times.length === STEPS, `${topic}: ${times.length} messages, expected ${STEPS}`);
        }
        const sceneTimes = received.get("/scene");
        for (let k = 0; k < STEPS; k += 1) {
          check(
            sceneTimes[k] === stepTimes.get(k),
            `/scene message ${k} at ${sceneTimes[k]} ns, step ${k} at ${stepTimes.get(k)} ns`,
          );
        }
        const seconds = [...new Set(sceneTimes.map((t) => (t - EPOCH_NS) / 1_000_000_000n))];
        check(
          JSON.stringify(seconds.map(String)) === JSON.stringify(["0", "1", "2"]),
          `/scene messages in simulated seconds ${seconds}, expected 0, 1, 2`,
        );
        console.log(
          `live_client: FoxgloveClient offering ${SDK_SUBPROTOCOL}: ${received.size} channels, ` +
            `${STEPS} messages each, every /scene decoded as foxglove.SceneUpdate from the ` +
            `advertised FileDescriptorSet (simulated seconds ${seconds.join(", ")}); ` +
            `the server closed and bn-cli exited 0`,
        );
      })(),
    ]);
  } finally {
    clearTimeout(timer);
    live?.close();
    if (server.child.exitCode === null && server.child.signalCode === null) {
      server.child.kill("SIGKILL");
    }
  }
});
