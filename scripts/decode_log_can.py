#!/usr/bin/env python3
"""A run log read as a stranger would: the independent Python `mcap` reader takes the DBC the
log carries as an attachment (`*.dbc`), Python `cantools` loads it, and every frame on
`/can/tx` and `/can/rx` is decoded by it. Prints one JSON object: the attachment used, frames
decoded per topic and message, and the frames that did not decode (unknown id or bad length),
with the reason of the first few. Usage: decode_log_can.py RUN.mcap"""
import json
import sys

import cantools
from mcap.reader import make_reader


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        dbcs = [a for a in reader.iter_attachments() if a.name.endswith(".dbc")]
        if not dbcs:
            print(json.dumps({"error": "no .dbc attachment"}))
            return 1
        db = cantools.database.load_string(dbcs[0].data.decode("utf-8"), "dbc")
        decoded, failed, reasons = {}, 0, []
        for _, channel, message in reader.iter_messages(topics=["/can/tx", "/can/rx"]):
            m = json.loads(message.data)
            try:
                dbc_message = db.get_message_by_frame_id(m["id"])
                dbc_message.decode(bytes.fromhex(m["data"]))
            except (KeyError, ValueError, cantools.database.errors.DecodeError) as e:
                failed += 1
                if len(reasons) < 5:
                    reasons.append(f"{channel.topic} 0x{m['id']:X}: {e}")
                continue
            per_topic = decoded.setdefault(channel.topic, {})
            per_topic[dbc_message.name] = per_topic.get(dbc_message.name, 0) + 1
    print(json.dumps({"dbc": dbcs[0].name, "decoded": decoded, "failed": failed,
                      "reasons": reasons}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
