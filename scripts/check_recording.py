#!/usr/bin/env python3
"""Reads a GLaM recording with the `mcap` package (independent of the Rust reader) and prints,
as JSON, per topic its message count and schema name, and the depth at given pixels of the
first front depth image:
  python scripts/check_recording.py FILE.mcap [--pixels i,j,...]
"""
import argparse
import base64
import json
import struct

from mcap.reader import make_reader


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--pixels", default="0")
    args = ap.parse_args()
    topics = {}
    depth = None
    with open(args.file, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            t = topics.setdefault(channel.topic, {"count": 0, "schema": schema.name if schema else None,
                                                  "encoding": channel.message_encoding})
            t["count"] += 1
            if channel.topic == "/camera/front/depth" and depth is None:
                m = json.loads(message.data)
                raw = base64.b64decode(m["data"])
                values = struct.unpack("<%df" % (len(raw) // 4), raw)
                depth = {"width": m["width"], "height": m["height"], "encoding": m["encoding"],
                         "values": [values[int(i)] for i in args.pixels.split(",")]}
    print(json.dumps({"topics": topics, "front_depth": depth}))


if __name__ == "__main__":
    main()
