"""Read MCAP recordings with the official Python reader (pip install mcap).

Usage: python python_mcap_reader.py FILE_OR_DASH...   ("-" = stdin, read as a
non-seekable stream). Prints one JSON object per input:
{"input": ..., "counts": {topic: n}, "schemas": {topic: [name, encoding]},
 "message_encodings": {topic: enc}, "summary_count": n or null}
Every JSON message is parsed with json.loads, every schema record of a
JSON-Schema kind too; any failure raises (non-zero exit).
"""

import json
import sys

from mcap.reader import make_reader


def read(name, stream):
    reader = make_reader(stream)
    counts, schemas, encodings = {}, {}, {}
    for schema, channel, message in reader.iter_messages():
        topic = channel.topic
        counts[topic] = counts.get(topic, 0) + 1
        encodings[topic] = channel.message_encoding
        if schema is not None:
            schemas[topic] = [schema.name, schema.encoding]
            if schema.encoding.endswith("jsonschema"):
                json.loads(schema.data)
        if channel.message_encoding == "json":
            body = json.loads(message.data)
            if not isinstance(body, dict):
                raise ValueError(f"{topic}: JSON body is not an object")
    summary_count = None
    if stream.seekable():
        summary = reader.get_summary()
        if summary is not None and summary.statistics is not None:
            summary_count = summary.statistics.message_count
    return {
        "input": name,
        "counts": counts,
        "schemas": schemas,
        "message_encodings": encodings,
        "summary_count": summary_count,
    }


def main():
    for arg in sys.argv[1:]:
        if arg == "-":
            print(json.dumps(read(arg, sys.stdin.buffer)))
        else:
            with open(arg, "rb") as f:
                print(json.dumps(read(arg, f)))


if __name__ == "__main__":
    main()
