"""The dashboard's listening socket: forwards each connection to the Foxglove SDK's server and
lets clients that only know the protocol's old name in.

The SDK (every foxglove-sdk release on PyPI) accepts only the WebSocket subprotocol
`foxglove.sdk.v1`, the new name of `foxglove.websocket.v1`; the messages are the same. Current
Foxglove apps offer both names; older Foxglove Studio, Lichtblick before 2025-12 and
roslibjs-foxglove offer only the old one and would get HTTP 400. This front renames the offer in
the client's handshake request to the SDK's name, and the SDK's answer back to the name the
client asked for; after the handshake it copies bytes both ways untouched.

Back-pressure is kept: each direction is a blocking copy, so a client that reads slowly fills
its socket, then the SDK's, and the SDK drops that client's oldest messages as it would without
the front. A client that goes away closes both sockets.
"""

from __future__ import annotations

import errno
import re
import socket
import threading

from dtwin_ros.errors import DtwinError

SDK_NAME = b'foxglove.sdk.v1'
OLD_NAME = b'foxglove.websocket.v1'
MAX_HEADER_BYTES = 16384
HANDSHAKE_TIMEOUT_S = 10.0
FRONT_BUFFER_BYTES = 65536  # a few hundred dashboard messages; 0.6 MB/s at 100 ms round trip
_PROTOCOL = re.compile(rb'^(sec-websocket-protocol:[ \t]*)(.*?)\r$', re.IGNORECASE | re.MULTILINE)


def rename_offer(request: bytes) -> tuple[bytes, bool]:
    """The handshake request with an old-name-only offer renamed; True when it was renamed."""
    match = _PROTOCOL.search(request)
    if match is None:
        return request, False
    offered = [p.strip() for p in match.group(2).split(b',')]
    if SDK_NAME in offered or OLD_NAME not in offered:
        return request, False
    return request[:match.start(2)] + SDK_NAME + request[match.end(2):], True


def rename_answer(response: bytes) -> bytes:
    """The SDK's handshake response, answering with the old name the client asked for."""
    match = _PROTOCOL.search(response)
    if match is None or match.group(2).strip() != SDK_NAME:
        return response
    return response[:match.start(2)] + OLD_NAME + response[match.end(2):]


class SubprotocolFront:
    """Listens on host:port (0: any free port, see .port) and forwards each connection to the
    SDK's server once `forward_to(port)` has named its loopback port."""

    def __init__(self, host: str, port: int) -> None:
        self.backend: tuple[str, int] | None = None
        self.listener = socket.socket(socket.AF_INET6 if ':' in host else socket.AF_INET)
        try:
            self.listener.bind((host, port))
        except OSError as exc:
            self.listener.close()
            if exc.errno == errno.EADDRINUSE:
                raise DtwinError(f'dashboard: port {port} on {host} is already in use; '
                                 'choose another with --port') from None
            raise DtwinError(f'dashboard: cannot serve on {host}:{port} ({exc})') from None
        self.listener.listen(16)
        self.port = self.listener.getsockname()[1]
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._accept, daemon=True, name='dashboard-front')
        self._thread.start()

    def forward_to(self, backend_port: int) -> None:
        self.backend = ('127.0.0.1', backend_port)

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                client, _ = self.listener.accept()
            except OSError:
                return  # closed
            threading.Thread(target=self._serve, args=(client,), daemon=True,
                             name='dashboard-client').start()

    def _serve(self, client: socket.socket) -> None:
        try:
            if self.backend is None:
                raise OSError('no server to forward to yet')
            upstream = socket.create_connection(self.backend, timeout=HANDSHAKE_TIMEOUT_S)
        except OSError:
            client.close()
            return
        try:
            client.settimeout(HANDSHAKE_TIMEOUT_S)
            request, rest = _read_header(client)
            request, renamed = rename_offer(request)
            upstream.sendall(request + rest)
            response, rest = _read_header(upstream)
            client.sendall((rename_answer(response) if renamed else response) + rest)
        except OSError:
            client.close()
            upstream.close()
            return
        client.settimeout(None)
        upstream.settimeout(None)
        # Small fixed buffers on the front's side, so that what a stalled client leaves unread
        # piles up in the SDK's queue (which drops the oldest), not in four kernel buffers.
        upstream.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, FRONT_BUFFER_BYTES)
        client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, FRONT_BUFFER_BYTES)
        threading.Thread(target=_copy, args=(upstream, client), daemon=True,
                         name='dashboard-to-client').start()
        _copy(client, upstream)

    def close(self) -> None:
        self._closed.set()
        try:
            self.listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.listener.close()
        self._thread.join(timeout=2.0)


def _read_header(sock: socket.socket) -> tuple[bytes, bytes]:
    """(HTTP header up to and including the blank line, the bytes read after it)."""
    data = b''
    while b'\r\n\r\n' not in data:
        chunk = sock.recv(4096)
        if not chunk or len(data) > MAX_HEADER_BYTES:
            raise OSError('no complete HTTP header')
        data += chunk
    end = data.index(b'\r\n\r\n') + 4
    return data[:end], data[end:]


def _copy(src: socket.socket, dst: socket.socket) -> None:
    """Copy until either side closes, then close both (the other copy then ends too)."""
    try:
        while chunk := src.recv(65536):
            dst.sendall(chunk)
    except OSError:
        pass
    finally:
        for sock in (src, dst):
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            sock.close()
