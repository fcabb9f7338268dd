#!/usr/bin/env python3
"""Reads a GLaM recording with the `mcap` package and its protobuf decoder (independent of the
Rust reader: the messages are decoded from the schemas the file carries) and prints, as JSON,
per topic its message count, schema name and encoding; the depth at given pixels of the first
front depth image; and the map tokens' count at the last step next to the number of new-token
points over all steps:
  python scripts/check_recording.py FILE.mcap [--pixels i,j,...]
"""
import argparse
import json
import struct

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


class JsonDecoderFactory(McapDecoderFactory):
    """The engine's own messages: JSON."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--pixels", default="0")
    args = ap.parse_args()
    topics = {}
    depth = None
    new_points = 0
    last_tokens = None
    with open(args.file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            t = topics.setdefault(channel.topic, {"count": 0, "schema": schema.name if schema else None,
                                                  "encoding": channel.message_encoding})
            t["count"] += 1
            if channel.topic == "/camera/front/depth" and depth is None:
                raw = decoded.data
                values = struct.unpack("<%df" % (len(raw) // 4), raw)
                depth = {"width": decoded.width, "height": decoded.height, "encoding": decoded.encoding,
                         "values": [values[int(i)] for i in args.pixels.split(",")]}
            elif channel.topic == "/map/new_tokens":
                assert decoded.point_stride == 12 and [x.name for x in decoded.fields] == ["x", "y", "z"]
                new_points += len(decoded.data) // decoded.point_stride
            elif channel.topic == "/map/check":
                last_tokens = decoded["tokens"]
    print(json.dumps({"topics": topics, "front_depth": depth,
                      "new_token_points": new_points, "last_step_tokens": last_tokens}))


if __name__ == "__main__":
    main()
