"""Runs one realtime session with the live view on 127.0.0.1 and one Foxglove client.

usage: live_session.py CLIENT SECONDS SUMMARY_JSON -- DAEMON ARGS...
  CLIENT none | read | stall (see live_client.py); SECONDS how long it reads or stalls.
Starts `DAEMON ARGS... --live 127.0.0.1:0 --summary-json SUMMARY_JSON`, waits for its line
`live view: ws://HOST:PORT`, runs the client against it and waits for the session to end.
Prints one JSON line: {"exit": code, "url": ..., "client": <live_client result or null>}.
The tests run it inside `unshare -n` with only `lo` up.
"""
import asyncio
import json
import sys
import tempfile

from live_client import session


async def run(client, seconds, summary, daemon):
    with tempfile.TemporaryFile() as err:
        proc = await asyncio.create_subprocess_exec(
            *daemon, "--live", "127.0.0.1:0", "--summary-json", summary,
            stdout=asyncio.subprocess.PIPE, stderr=err,
        )
        url = None
        while url is None:
            line = await asyncio.wait_for(proc.stdout.readline(), timeout=60)
            if not line:
                break
            text = line.decode()
            if text.startswith("live view: "):
                url = text.split(": ", 1)[1].strip()
        result = None
        if url is not None and client != "none":
            result = await session(url, client, seconds)
        await proc.stdout.read()
        code = await proc.wait()
        if code != 0:
            err.seek(0)
            sys.stderr.write(err.read().decode(errors="replace"))
    return {"exit": code, "url": url, "client": result}


def main():
    client, seconds, summary = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    if sys.argv[4] != "--":
        raise SystemExit("usage: live_session.py CLIENT SECONDS SUMMARY_JSON -- DAEMON ARGS...")
    result = asyncio.run(run(client, seconds, summary, sys.argv[5:]))
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
