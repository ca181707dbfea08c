// A Foxglove WebSocket client (Foxglove's own @foxglove/ws-protocol) of the live view.
//
//   node live_client.mjs ws://127.0.0.1:8765 TIMEOUT_SECONDS
//
// Connects as soon as the server is up (retrying), stays until the server goes away (the live
// view stops with its run) or the timeout, then
// subscribes to /joint_states (decoded from CDR with @foxglove/rosmsg2-serialization and the
// advertised ros2msg schema), /tf (foxglove.FrameTransforms, protobuf: decoded with the advertised
// FileDescriptorSet) and /robot_description; prints one JSON object: the advertised channels, the
// joint samples and the frames received, and the URDF's length.
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const SUBPROTOCOL = "foxglove.sdk.v1";
const parseMessageDefinition = rosmsg.parse;
const { MessageReader } = rosmsg2;

const [url, seconds] = [process.argv[2], Number(process.argv[3] ?? 60)];
const channels = new Map();
const decoders = new Map();
const out = { channels: [], joint_states: [], frames: [], robot_description: 0, errors: [] };

function decoderFor(channel) {
  if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
    const reader = new MessageReader(parseMessageDefinition(channel.schema, { ros2: true }));
    return (data) => reader.readMessage(data);
  }
  if (channel.encoding === "protobuf") {
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
    return (data) => type.toObject(type.decode(data), { longs: Number, defaults: true });
  }
  throw new Error(`no decoder for ${channel.topic} (${channel.encoding})`);
}

const wanted = new Set(["/joint_states", "/tf", "/robot_description"]);
function attach(client) {
client.on("advertise", (advertised) => {
  for (const channel of advertised) {
    out.channels.push({
      topic: channel.topic,
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding,
    });
    if (!wanted.has(channel.topic)) continue;
    try {
      decoders.set(channel.id, decoderFor(channel));
      channels.set(client.subscribe(channel.id), channel);
    } catch (err) {
      out.errors.push(String(err));
    }
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const channel = channels.get(subscriptionId);
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  try {
    const msg = decoders.get(channel.id)(bytes);
    if (channel.topic === "/joint_states") {
      const { sec, nanosec } = msg.header.stamp;
      out.joint_states.push({ sec, nsec: nanosec, name: msg.name, position: Array.from(msg.position) });
    } else if (channel.topic === "/tf") {
      out.frames.push(msg.transforms);
    } else {
      out.robot_description = msg.data.length;
    }
  } catch (err) {
    out.errors.push(`${channel.topic}: ${err}`);
  }
});
}

let finished = false;
function finish() {
  if (finished) return;
  finished = true;
  // Exit once the whole output is written (a pipe takes 64 KiB at a time).
  process.stdout.write(JSON.stringify(out), () => process.exit(0));
}

function connect() {
  // The SDK's server speaks the same protocol under its new name, foxglove.sdk.v1 (the client
  // leaves the subprotocol to the WebSocket it is given).
  const ws = new WebSocket(url, [SUBPROTOCOL]);
  let opened = false;
  ws.on("open", () => {
    opened = true;
  });
  ws.on("error", () => {
    if (!opened) setTimeout(connect, 100); // not up yet: try again
  });
  ws.on("close", () => {
    if (opened) finish(); // the server went away: the run is over
  });
  attach(new FoxgloveClient({ ws }));
}

connect();
setTimeout(finish, seconds * 1000);
