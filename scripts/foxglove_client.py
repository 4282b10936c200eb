#!/usr/bin/env python3
"""An independent client of the Foxglove WebSocket protocol, for the tests
of `touchdown emulate --live` and `touchdown replay --live`.

It speaks the protocol from its specification
(https://github.com/foxglove/ws-protocol/blob/main/docs/spec.md) with the `websockets` package:
it reads the server's advertisements, subscribes to the topics asked for, and decodes every
message by the schema its channel advertised: JSON with `json`, protobuf with `protobuf` (the
advertised FileDescriptorSet, through Python's `protobuf` package). It prints one JSON object:
the server's info, the advertised channels, and per topic the messages received.

  foxglove_client.py URL TOPIC [TOPIC ...] [--seconds S] [--stall] [--seek NS] [--until-ended]

It ends when the server closes the connection or after S seconds (default 30).
--stall subscribes and then reads nothing (a stalled client) until then.
--seek NS asks the server (playback control) to play from log time NS once subscribed.
--until-ended ends 1 s after the server says playback has ended.
"""

import argparse
import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory

# The protocol's subprotocol names: the SDK's current one, then the original ws-protocol's.
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02
OP_PLAYBACK_STATE = 0x05
OP_PLAYBACK_CONTROL_REQUEST = 0x03
PLAYBACK_ENDED = 3


def protobuf_decoder(schema_name, schema_b64):
    pool = descriptor_pool.DescriptorPool()
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))

    def decode(payload):
        msg = cls.FromString(payload)
        return json_format.MessageToDict(msg, preserving_proto_field_name=True)

    return decode


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("topics", nargs="+")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--stall", action="store_true")
    ap.add_argument("--seek", type=int)
    ap.add_argument("--until-ended", action="store_true")
    args = ap.parse_args()

    out = {"server_info": None, "channels": [], "messages": {t: [] for t in args.topics},
           "times": 0, "playback_states": [], "closed": None}
    decoders = {}
    by_subscription = {}
    next_id = 1
    # max_size None: a message of any size; small read buffers make a stall show quickly.
    async with websockets.connect(args.url, subprotocols=SUBPROTOCOLS, max_size=None, close_timeout=1,
                                  max_queue=1 if args.stall else 4096) as ws:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + args.seconds
        subscribed = False
        try:
            while True:
                remaining = deadline - loop.time()
                if remaining <= 0:
                    break
                if args.stall and subscribed:
                    await asyncio.sleep(remaining)
                    break
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=remaining)
                except asyncio.TimeoutError:
                    break
                if isinstance(raw, str):
                    m = json.loads(raw)
                    if m["op"] == "serverInfo":
                        out["server_info"] = m
                    elif m["op"] == "advertise":
                        subs = []
                        for c in m["channels"]:
                            out["channels"].append({k: c[k] for k in ("id", "topic", "encoding", "schemaName", "schemaEncoding")})
                            if c["topic"] not in args.topics:
                                continue
                            if c["encoding"] == "json":
                                decoders[c["id"]] = lambda p: json.loads(p)
                            elif c["encoding"] == "protobuf":
                                decoders[c["id"]] = protobuf_decoder(c["schemaName"], c["schema"])
                            else:
                                continue
                            by_subscription[next_id] = (c["topic"], c["id"])
                            subs.append({"id": next_id, "channelId": c["id"]})
                            next_id += 1
                        if subs:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                            subscribed = True
                            if args.seek is not None:
                                rid = b"seek"
                                req = struct.pack("<BBfBQI", OP_PLAYBACK_CONTROL_REQUEST, 0, 1.0, 1, args.seek, len(rid)) + rid
                                await ws.send(req)
                    continue
                op = raw[0]
                if op == OP_MESSAGE_DATA:
                    sub, t = struct.unpack_from("<IQ", raw, 1)
                    topic, cid = by_subscription[sub]
                    out["messages"][topic].append({"log_time_ns": t, "value": decoders[cid](raw[13:])})
                elif op == OP_TIME:
                    out["times"] += 1
                elif op == OP_PLAYBACK_STATE:
                    status, now, speed, did_seek = struct.unpack_from("<BQfB", raw, 1)
                    out["playback_states"].append({"status": status, "current_time": now, "did_seek": bool(did_seek)})
                    # The state comes on the server's control plane, the messages on its data
                    # plane: the last messages may still be on their way. Read on briefly.
                    if args.until_ended and status == PLAYBACK_ENDED:
                        deadline = min(deadline, loop.time() + 1.0)
        except websockets.ConnectionClosed as e:
            out["closed"] = str(e)
    json.dump(out, sys.stdout)


asyncio.run(main())
