"""scalestaind's HTTP port against a hostile client, end to end: the probe's reproductions replayed as raw bytes
over a socket, asserting on the status lines that come back before the daemon closes the connection.

- request smuggling: POST /healthz with `Transfer-Encoding: identity` (gzip, xchunked) and a body that is a
  second request (GET /api/v1/jobs with the ops token) gets one 501 and the connection closed, the body never
  answered; `chunked, identity` gets one 400; Transfer-Encoding with Content-Length (either order) one 400;
  HTTP/1.1 without Host or with two Host fields one 400; each refusal is counted in
  scalestain_http_refused_requests_total{reason} and logged once (event=http_request_refused, client);
- an empty STOW-RS body (Content-Length: 0, and chunked with no chunk) gets a 400 saying the body is empty,
  not an empty reply;
- a 404 under /viewer/ names no server path, and a symbolic link in the viewer folder is not followed;
- every response carries X-Content-Type-Options: nosniff;
- the Authorization scheme is case-insensitive (BEARER, BeArEr);
- a daemon whose tokens file holds no token warns at start-up (event=http_tokens_empty) and refuses /metrics.
"""
import os
import re
import socket
import sys
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

STOW_TYPE = 'multipart/related; type="application/dicom"; boundary=hostile-boundary'


def exchange(port, data, silence=10):
    """Sends `data` on a new connection and returns every byte until the daemon closes it (or is silent for
    `silence` seconds: a daemon that keeps the connection open, whose answers the caller then judges)."""
    out = b""
    with socket.create_connection(("127.0.0.1", port), timeout=silence) as s:
        s.sendall(data)
        while True:
            try:
                piece = s.recv(65536)
            except (socket.timeout, ConnectionResetError):
                break
            if not piece:
                break
            out += piece
    return out


def responses(raw):
    """The responses in `raw`, in order: (status, headers with lower-case names, body)."""
    out = []
    while raw:
        head, sep, rest = raw.partition(b"\r\n\r\n")
        if not sep:
            lib.fail(f"bytes that are no response: {raw[:300]!r}")
        lines = head.decode("latin-1").split("\r\n")
        m = re.fullmatch(r"HTTP/1\.[01] (\d{3}) .*", lines[0])
        if not m:
            lib.fail(f"no status line: {lines[0]!r}")
        headers = {}
        for line in lines[1:]:
            name, _, value = line.partition(":")
            headers[name.strip().lower()] = value.strip()
        length = int(headers.get("content-length", "0"))
        out.append((int(m.group(1)), headers, rest[:length].decode("utf-8", "replace")))
        raw = rest[length:]
    return out


def urlopen(daemon, method, path, authorization=None, headers=None):
    headers = dict(headers or {})
    if authorization:
        headers["Authorization"] = authorization
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}{path}", method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read().decode()


def body(args, procs):
    work = lib.fresh_dir(args.work)
    tokens_file = os.path.join(work, "tokens")
    tokens = {}
    for name, role in (("prometheus", "ops"), ("scanner-1", "ingest")):
        tokens[role] = lib.run([args.cli, "token", "add", "--file", tokens_file, "--name", name,
                                "--role", role]).stdout.strip()
    # A viewer folder of its own: a file, a link out of it and a link inside it.
    viewer = lib.fresh_dir(os.path.join(work, "viewer"))
    with open(os.path.join(viewer, "index.html"), "w") as f:
        f.write("<!doctype html><title>viewer</title>")
    with open(os.path.join(work, "secret.txt"), "w") as f:
        f.write("SECRET-OUTSIDE-THE-VIEWER")
    os.symlink(os.path.join(work, "secret.txt"), os.path.join(viewer, "out.js"))
    os.symlink("index.html", os.path.join(viewer, "alias.html"))
    storage = lib.fresh_dir(os.path.join(work, "storage"))
    daemon = lib.Daemon(args, procs, storage, wait_dicom=False,
                        settings=[f"http.tokens_file={tokens_file}", f"http.viewer_directory={viewer}"])
    port = daemon.http_port
    ops = f"Bearer {tokens['ops']}"
    seen = []  # every response, for the nosniff check
    refused = {}  # reason -> refusals sent

    def only_response(request, status, reason, what):
        """`request` gets exactly one response, with `status`, and the connection is closed after it."""
        got = responses(exchange(port, request))
        seen.extend(got)
        if [g[0] for g in got] != [status]:
            lib.fail(f"{what}: expected one {status}, got statuses {[g[0] for g in got]}: "
                     f"{[g[2][:200] for g in got]}")
        if got[0][1].get("connection", "").lower() != "close":
            lib.fail(f"{what}: the {status} does not say Connection: close: {got[0][1]}")
        refused[reason] = refused.get(reason, 0) + 1
        print(f"{what}: {status} {got[0][2]}")
        return got[0]

    # The smuggled second request: the job list, with a token that may read it.
    smuggled = f"GET /api/v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: {ops}\r\n\r\n".encode()
    for coding in ("identity", "gzip", "xchunked"):
        _, _, text = only_response(b"POST /healthz HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: " + coding.encode() +
                                   b"\r\n\r\n" + smuggled, 501, "unsupported_transfer_encoding",
                                   f"Transfer-Encoding: {coding}")
        if "jobs" in text:
            lib.fail(f"the answer to Transfer-Encoding: {coding} holds the job list: {text}")
    only_response(b"POST /healthz HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked, identity\r\n\r\n0\r\n\r\n" +
                  smuggled, 400, "bad_transfer_encoding", "Transfer-Encoding: chunked, identity")
    # Both lengths: Beast's parser refuses a Transfer-Encoding after a Content-Length (malformed), the server a
    # Content-Length after another coding.
    only_response(b"POST /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n"
                  b"0\r\n\r\n" + smuggled, 400, "malformed", "Content-Length then Transfer-Encoding: chunked")
    only_response(b"POST /healthz HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: identity\r\nContent-Length: 5\r\n\r\n"
                  b"0\r\n\r\n" + smuggled, 400, "transfer_encoding_and_content_length",
                  "Transfer-Encoding: identity then Content-Length")
    only_response(b"GET /healthz HTTP/1.1\r\n\r\n", 400, "missing_host", "HTTP/1.1 without Host")
    only_response(b"GET /healthz HTTP/1.1\r\nHost: a\r\nHost: b\r\n\r\n", 400, "duplicate_host", "two Host fields")

    # An honest client on the same port is unaffected, pipelining included.
    got = responses(exchange(port, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
                                   b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"))
    seen.extend(got)
    if [g[0] for g in got] != [200, 200]:
        lib.fail(f"two pipelined GET /healthz got {[g[0] for g in got]}")

    # An empty STOW-RS body is answered (it used to get no answer at all), as the chunked empty one is.
    ingest = f"Authorization: Bearer {tokens['ingest']}\r\nContent-Type: {STOW_TYPE}\r\n".encode()
    for framing in (b"Content-Length: 0\r\n\r\n", b"Transfer-Encoding: chunked\r\n\r\n0\r\n\r\n"):
        got = responses(exchange(port, b"POST /dicom-web/studies HTTP/1.1\r\nHost: x\r\nConnection: close\r\n" +
                                 ingest + framing))
        seen.extend(got)
        if [g[0] for g in got] != [400] or "body is empty" not in got[0][2]:
            lib.fail(f"an empty STOW-RS body ({framing!r}) got {[(g[0], g[2][:200]) for g in got]}, expected one "
                     "400 saying the body is empty")
        print(f"empty STOW-RS ({framing.split(b':')[0].decode()}): 400 {got[0][2]}")

    # The viewer: no server path in a 404, no link followed (out of the folder or inside it).
    for path in ("/viewer/missing.js", "/viewer/out.js", "/viewer/alias.html"):
        status, headers, text = urlopen(daemon, "GET", path)
        seen.append((status, {k.lower(): v for k, v in headers.items()}, text))
        if status != 404:
            lib.fail(f"GET {path} answered {status}, expected 404: {text[:200]}")
        for leak in (work, viewer, storage, "SECRET"):
            if leak in text:
                lib.fail(f"GET {path}: the 404 holds {leak!r}: {text}")
    status, headers, text = urlopen(daemon, "GET", "/viewer/")
    seen.append((status, {k.lower(): v for k, v in headers.items()}, text))
    if status != 200 or "<title>viewer</title>" not in text:
        lib.fail(f"GET /viewer/ answered {status}: {text[:200]}")

    # The scheme in any case; refusals and a metrics scrape also carry nosniff.
    for scheme in ("BEARER", "BeArEr", "bearer"):
        status, headers, text = urlopen(daemon, "GET", "/metrics", f"{scheme} {tokens['ops']}")
        seen.append((status, {k.lower(): v for k, v in headers.items()}, text))
        if status != 200:
            lib.fail(f"/metrics with the scheme {scheme} answered {status}: {text[:200]}")
    status, headers, text = urlopen(daemon, "GET", "/metrics")
    seen.append((status, {k.lower(): v for k, v in headers.items()}, text))
    if status != 401:
        lib.fail(f"/metrics without a token answered {status}")
    sniffable = [(s, h) for s, h, _ in seen if h.get("x-content-type-options") != "nosniff"]
    if sniffable:
        lib.fail(f"responses without X-Content-Type-Options: nosniff: {sniffable}")
    print(f"{len(seen)} responses, every one with X-Content-Type-Options: nosniff")

    _, _, text = urlopen(daemon, "GET", "/metrics", ops)
    metrics = lib.parse_metrics(text)
    for reason, want in refused.items():
        got = metrics.get(f'scalestain_http_refused_requests_total{{reason="{reason}"}}')
        if got != want:
            lib.fail(f'scalestain_http_refused_requests_total{{reason="{reason}"}} is {got}, expected {want}')
    lines = [line for line in list(daemon.lines) if "event=http_request_refused" in line]
    if len(lines) != sum(refused.values()) or not all("client=127.0.0.1" in line for line in lines):
        lib.fail(f"expected {sum(refused.values())} event=http_request_refused lines with the client, got:\n" +
                 "\n".join(lines))
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 on SIGTERM")

    # A tokens file without a token: a warning at start-up saying what it means, and every protected route
    # refused.
    empty = os.path.join(work, "empty-tokens")
    with open(empty, "w") as f:
        f.write("# no token yet\n")
    locked = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage-locked")), wait_dicom=False,
                        settings=[f"http.tokens_file={empty}"])
    if not locked.logged("event=http_tokens_empty", "401"):
        lib.fail("a daemon whose tokens file holds no token did not warn at start-up; log:\n" + locked.log())
    status, _, _ = urlopen(locked, "GET", "/metrics", ops)
    if status != 401:
        lib.fail(f"/metrics on a daemon without tokens answered {status}, expected 401")
    locked.stop()


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
