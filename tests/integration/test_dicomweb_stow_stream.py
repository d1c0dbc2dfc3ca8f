"""STOW-RS bodies are streamed: a body of several hundred MiB passes through scalestaind in bounded memory.

One daemon receives by STOW-RS a synthetic uncompressed slide (`scalestain synth`) plus copies of its base
level under new SOP Instance UIDs, about 300 MiB in one body, sent from the files in pieces. Checked:
- a client that sends half of that body and disconnects: the body was being spooled to the store's temp
  folder (a file there grew), and afterwards no temp file is left and no instance of the body is stored;
- the whole body: 200 with every instance in the Referenced SOP Sequence, each stored file's sha256 equal
  to the file sent, the temp folder empty;
- the daemon's peak resident memory (VmHWM) over the STOW rose by less than the largest instance (which
  validation may read once) plus 32 MiB of buffers and allocator slack, and that bound is below a quarter
  of the body: a body held in memory (at least its size) cannot pass.
"""
import http.client
import json
import os
import socket
import struct
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

BOUNDARY = "stow-stream-boundary"
MIB = 1 << 20


def body_pieces(files):
    """The multipart body as (bytes | path) pieces, and its length."""
    pieces, length = [], 0
    for f in files:
        head = f"--{BOUNDARY}\r\nContent-Type: application/dicom\r\n\r\n".encode()
        pieces += [head, f, b"\r\n"]
        length += len(head) + os.path.getsize(f) + 2
    tail = f"--{BOUNDARY}--\r\n".encode()
    pieces.append(tail)
    return pieces, length + len(tail)


def send_pieces(send, pieces, stop_after=None):
    """Sends the body in 1 MiB writes; with stop_after, only that many bytes."""
    sent = 0
    for piece in pieces:
        if isinstance(piece, bytes):
            chunks = [piece]
        else:
            with open(piece, "rb") as fh:
                chunks = list(iter(lambda: fh.read(MIB), b""))
        for chunk in chunks:
            if stop_after is not None and sent + len(chunk) > stop_after:
                send(chunk[:stop_after - sent])
                return
            send(chunk)
            sent += len(chunk)


def request_head(length):
    return (f"POST /dicom-web/studies HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {length}\r\n"
            f'Content-Type: multipart/related; type="application/dicom"; boundary={BOUNDARY}\r\n'
            "Accept: application/dicom+json\r\n\r\n").encode()


def temp_files(daemon):
    folder = os.path.join(daemon.storage, "tmp")
    return [os.path.join(folder, n) for n in os.listdir(folder)] if os.path.isdir(folder) else []


def stored_files(daemon):
    return lib.dicom_files(os.path.join(daemon.storage, "instances")) if os.path.isdir(
        os.path.join(daemon.storage, "instances")) else []


def body(args, procs):
    lib.require_tools()
    work = lib.fresh_dir(args.work)
    slide = lib.synth(args.cli, os.path.join(work, "synth"), 3000, 3000, "--tile", "256", "--seed", "11",
                      "--codec", "uncompressed")
    base = max(slide, key=os.path.getsize)
    files = slide + lib.uid_copies(base, os.path.join(work, "copies"), 10)
    pieces, length = body_pieces(files)
    largest = max(os.path.getsize(f) for f in files)
    if length < 256 * MIB:
        lib.fail(f"the body is {length} bytes; the test needs several hundred MiB")
    sops = {str(lib.read(f, pixels=False).SOPInstanceUID): lib.sha256_file(f) for f in files}
    print(f"body: {len(files)} instances, {length / MIB:.0f} MiB, largest {largest / MIB:.1f} MiB")

    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=[
        "jobs.stable_seconds=3600", f"http.max_stow_bytes={length + MIB}"], wait_dicom=False)

    # A client that goes away mid-body.
    sock = socket.create_connection(("127.0.0.1", daemon.http_port), timeout=60)
    sock.sendall(request_head(length))
    send_pieces(sock.sendall, pieces, stop_after=length // 2)
    spooled = lib.wait_until(lambda: [f for f in temp_files(daemon) if os.path.getsize(f) > 0], 30,
                             "the body spooled to the store's temp folder", log=daemon)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # a reset, not a close
    sock.close()
    lib.wait_until(lambda: not temp_files(daemon), 30, "the temp folder emptied after the disconnect", log=daemon)
    if stored_files(daemon):
        lib.fail(f"a body cut short stored instances: {stored_files(daemon)[:5]}")
    print(f"disconnect mid-body: {os.path.basename(spooled[0])} removed, nothing stored")

    # The whole body.
    before = lib.vm_hwm(daemon.proc.pid)
    conn = http.client.HTTPConnection("127.0.0.1", daemon.http_port, timeout=600)
    conn.putrequest("POST", "/dicom-web/studies", skip_host=True, skip_accept_encoding=True)
    for line in request_head(length).decode().split("\r\n")[1:]:
        if line:
            name, value = line.split(": ", 1)
            conn.putheader(name, value)
    conn.endheaders()
    started = time.monotonic()
    send_pieces(conn.send, pieces)
    response = conn.getresponse()
    answer = response.read()
    seconds = time.monotonic() - started
    if response.status != 200:
        lib.fail(f"STOW-RS answered {response.status}: {answer[:500]!r}")
    referenced = json.loads(answer).get("00081199", {}).get("Value", [])
    if {r["00081155"]["Value"][0] for r in referenced} != set(sops):
        lib.fail(f"the answer does not reference exactly the instances sent: {answer[:800]!r}")
    after = lib.vm_hwm(daemon.proc.pid)

    stored = {str(lib.read(f, pixels=False).SOPInstanceUID): f for f in stored_files(daemon)}
    for sop, digest in sops.items():
        if sop not in stored:
            lib.fail(f"{sop} is not stored")
        if lib.sha256_file(stored[sop]) != digest:
            lib.fail(f"{sop} is stored with other bytes than sent")
    if temp_files(daemon):
        lib.fail(f"temp files left after the STOW: {temp_files(daemon)}")

    rise = after - before
    bound = largest + 32 * MIB
    print(f"STOW of {length / MIB:.0f} MiB in {seconds:.1f} s; VmHWM {before / MIB:.0f} -> {after / MIB:.0f} MiB "
          f"(rise {rise / MIB:.1f} MiB, bound {bound / MIB:.1f} MiB, body/4 {length / 4 / MIB:.0f} MiB)")
    if bound >= length / 4:
        lib.fail("the memory bound is not below a quarter of the body: the test would not show streaming")
    if rise > bound:
        lib.fail(f"peak memory rose by {rise} bytes over a {length}-byte STOW, more than {bound}")
    code = daemon.stop()
    if code != 0:
        lib.fail(f"scalestaind exited {code} after SIGTERM; log:\n" + daemon.log())


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
