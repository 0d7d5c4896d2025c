"""A Foxglove WebSocket client in its own process (websockets only, no dtwin_ros imports): it
subscribes to every advertised channel, prints 'subscribed N' once it has, then counts the
messages of each channel and checks each JSON message against its channel's JSON schema until
the server closes the connection (or --max-wall-s), and prints one JSON line:
{"counts": {topic: n}, "violations": {topic: first problem}, "channels": [topics]}.

    python foxglove_client.py ws://127.0.0.1:8765 --expect 13
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
TYPES = {'number': (int, float), 'object': (dict,), 'array': (list,), 'string': (str,),
         'boolean': (bool,), 'integer': (int,)}


def violation(schema: dict[str, Any], message: Any) -> str | None:
    """The first way `message` breaks `schema` (type of the object and of each property, no
    property the schema does not declare), or None."""
    if not isinstance(message, dict):
        return f'not an object: {message!r}'
    props = schema.get('properties', {})
    for key, value in message.items():
        if key not in props:
            return f'field {key!r} is not in the schema'
        want = props[key].get('type')
        types = want if isinstance(want, list) else [want]
        ok = any(t == 'null' and value is None
                 or t in TYPES and isinstance(value, TYPES[t])
                 and not (t in ('number', 'integer') and isinstance(value, bool))
                 for t in types)
        if not ok:
            return f'{key} = {value!r} where the schema says {want}'
    for key in schema.get('required', ()):
        if key not in message:
            return f'required field {key!r} missing'
    return None


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('url')
    p.add_argument('--expect', type=int, default=1, help='wait for this many channels')
    p.add_argument('--max-wall-s', type=float, default=300.0)
    args = p.parse_args()
    deadline_s = time.monotonic() + args.max_wall_s
    with connect(args.url, subprotocols=SUBPROTOCOLS, open_timeout=10, close_timeout=1,
                 max_size=None) as ws:
        channels: dict[int, dict[str, Any]] = {}
        advertise_until_s = time.monotonic() + 10.0
        while len(channels) < args.expect and time.monotonic() < advertise_until_s:
            frame = ws.recv(timeout=max(0.01, advertise_until_s - time.monotonic()))
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get('op') == 'advertise':
                    channels.update({c['id']: c for c in message['channels']})
        subs = dict(enumerate(channels.values(), start=1))
        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': c['id']} for sub_id, c in subs.items()]}))
        print(f'subscribed {len(subs)}', flush=True)
        schemas = {sub_id: json.loads(c['schema']) if c['encoding'] == 'json' else None
                   for sub_id, c in subs.items()}
        counts = {c['topic']: 0 for c in subs.values()}
        violations: dict[str, str] = {}
        while time.monotonic() < deadline_s:
            try:
                frame = ws.recv(timeout=max(0.01, deadline_s - time.monotonic()))
            except (TimeoutError, ConnectionClosed):
                break
            if not isinstance(frame, bytes) or frame[0] != 0x01:
                continue
            sub_id = struct.unpack_from('<I', frame, 1)[0]
            topic = subs[sub_id]['topic']
            counts[topic] += 1
            schema = schemas[sub_id]
            if schema is not None and topic not in violations:
                problem = violation(schema, json.loads(frame[13:]))
                if problem is not None:
                    violations[topic] = problem
    print(json.dumps({'counts': counts, 'violations': violations,
                      'channels': sorted(counts)}), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
