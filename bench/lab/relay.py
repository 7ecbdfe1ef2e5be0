"""A TCP relay that delays every byte by a fixed time in each direction: added latency where the
kernel has no netem qdisc.

    python bench/lab/relay.py --listen 10.231.0.1:7448 --to 127.0.0.1:7447 --delay-ms 20

Each chunk read from one side is written to the other ``--delay-ms`` after it was read, in order,
so the round trip through the relay grows by twice the delay; the bytes are untouched (TLS passes
through). Prints ``relay: listening on HOST:PORT`` once it accepts connections.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import sys


def _split(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    return host, int(port)


def _no_delay(writer: asyncio.StreamWriter) -> None:
    sock = writer.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay_s: float) -> None:
    """Copy reader to writer, each chunk delay_s after it was read."""
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

    async def send() -> None:
        while True:
            due, data = await queue.get()
            if not data:
                break
            wait = due - loop.time()
            if wait > 0:
                await asyncio.sleep(wait)
            writer.write(data)
            await writer.drain()

    sender = asyncio.create_task(send())
    try:
        while data := await reader.read(65536):
            queue.put_nowait((loop.time() + delay_s, data))
    except ConnectionError:
        pass
    queue.put_nowait((0.0, b""))
    try:
        await sender
    except ConnectionError:
        pass
    writer.close()


async def _serve(listen: str, to: str, delay_s: float) -> None:
    target_host, target_port = _split(to)

    async def handle(c_reader: asyncio.StreamReader, c_writer: asyncio.StreamWriter) -> None:
        try:
            t_reader, t_writer = await asyncio.open_connection(target_host, target_port)
        except OSError:
            c_writer.close()
            return
        _no_delay(c_writer)
        _no_delay(t_writer)
        await asyncio.gather(_pipe(c_reader, t_writer, delay_s), _pipe(t_reader, c_writer, delay_s))

    host, port = _split(listen)
    server = await asyncio.start_server(handle, host, port)
    print(f"relay: listening on {host}:{port}, delaying {delay_s * 1000:g} ms each way to {to}", flush=True)
    async with server:
        await server.serve_forever()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", required=True, metavar="HOST:PORT")
    parser.add_argument("--to", required=True, metavar="HOST:PORT")
    parser.add_argument("--delay-ms", type=float, required=True)
    args = parser.parse_args(argv)
    try:
        asyncio.run(_serve(args.listen, args.to, args.delay_ms / 1000.0))
    except KeyboardInterrupt:
        return 0
    except OSError as err:
        print(f"relay: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
